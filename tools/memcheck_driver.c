/*
 * memcheck_driver: drive one FMI 2.0 co-simulation binary through complete life cycles, for
 * valgrind memcheck (tools/memcheck.py runs it for every FMU of the project).
 *
 *     memcheck_driver <extracted FMU folder> [cycles [name=value ...]]
 *
 * name=value pairs set parameters at initialization (e.g. a shorter road, so that a cycle
 * costs less under valgrind); every 100th cycle (the 100th, 200th, ...) keeps the defaults.
 * What it needs (the model identifier, the GUID, the variables) comes from the folder's
 * modelDescription.xml, so any FMU of the project works without changes here.
 *
 * One cycle: instantiate, set up, initialize on set inputs, step with inputs and input
 * derivatives, read every output, save / restore / serialize / deserialize FMU states, take
 * a few error paths that allocate (a truncated and a corrupted serialized state, an unknown
 * value reference, a NaN input, a zero step), sometimes reset and initialize again,
 * terminate, free. Every call's status is checked against what it must be; a mismatch ends
 * the program with status 2. Exit status 0: all cycles ran.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_VARS 4096

typedef struct {
    char name[128];
    unsigned vr;
    char type;       /* 'R', 'I', 'B', 'S' */
    char causality;  /* 'p'arameter, 'c'alculated, 'i'nput, 'o'utput, 'l'ocal */
} Var;

static Var vars[MAX_VARS];
static int n_vars;
static char guid[128], identifier[256];
static long n_messages, n_calls;

/* ---- modelDescription.xml: just the attributes this driver needs ------------------------ */

static char *read_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = malloc((size_t)n + 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    if (buf) buf[n] = '\0';
    fclose(f);
    return buf;
}

/* value of attribute `name` inside [start, end) into out; 0 if absent */
static int attribute(const char *start, const char *end, const char *name, char *out, size_t len) {
    size_t n = strlen(name);
    for (const char *p = start; p + n + 2 < end; p++) {
        if (strncmp(p, name, n) == 0 && p[n] == '=' && p[n + 1] == '"' && (p == start || p[-1] == ' ' || p[-1] == '\n')) {
            const char *v = p + n + 2, *q = strchr(v, '"');
            if (!q || q > end || (size_t)(q - v) >= len) return 0;
            memcpy(out, v, (size_t)(q - v));
            out[q - v] = '\0';
            return 1;
        }
    }
    return 0;
}

static int parse_description(const char *xml) {
    const char *root = strstr(xml, "<fmiModelDescription");
    const char *cs = strstr(xml, "<CoSimulation");
    if (!root || !cs || !attribute(root, strchr(root, '>'), "guid", guid, sizeof guid) ||
        !attribute(cs, strchr(cs, '>'), "modelIdentifier", identifier, sizeof identifier))
        return 0;
    for (const char *p = strstr(xml, "<ScalarVariable"); p; p = strstr(p + 1, "<ScalarVariable")) {
        const char *end = strstr(p, "</ScalarVariable>");
        const char *tag_end = strchr(p, '>');
        if (!end || !tag_end || n_vars >= MAX_VARS) return 0;
        char vr[32], caus[32] = "local";
        Var *v = &vars[n_vars];
        if (!attribute(p, tag_end, "valueReference", vr, sizeof vr) ||
            !attribute(p, tag_end, "name", v->name, sizeof v->name))
            return 0;
        attribute(p, tag_end, "causality", caus, sizeof caus);
        n_vars++;
        v->vr = (unsigned)strtoul(vr, NULL, 10);
        v->causality = strcmp(caus, "calculatedParameter") == 0 ? 'c' : caus[0];
        const char *t = tag_end + 1;
        while (*t && *t != '<') t++;
        v->type = strncmp(t, "<Real", 5) == 0 ? 'R' : strncmp(t, "<Integer", 8) == 0 ? 'I'
                  : strncmp(t, "<Boolean", 8) == 0 ? 'B' : strncmp(t, "<String", 7) == 0 ? 'S' : 'I';
    }
    return n_vars > 0;
}

static int select_vars(char type, const char *causalities, fmi2ValueReference *out) {
    int n = 0;
    for (int k = 0; k < n_vars; k++)
        if (vars[k].type == type && strchr(causalities, vars[k].causality)) out[n++] = vars[k].vr;
    return n;
}

/* ---- the FMI functions -------------------------------------------------------------------- */

static struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetRealStatusTYPE *GetRealStatus;
} fmi;

static void *need(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "memcheck_driver: %s not exported\n", name);
        exit(1);
    }
    return f;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)name; (void)status; (void)category;
    n_messages++;
    if (getenv("MEMCHECK_VERBOSE")) fprintf(stderr, "  [%s] %s\n", category, message);
}

static int cycle_no;

static void expect(fmi2Status got, int ok_wanted, const char *what) {
    n_calls++;
    if ((got <= fmi2Warning) != ok_wanted) {
        fprintf(stderr, "memcheck_driver: cycle %d: %s returned %d, expected %s\n", cycle_no, what,
                (int)got, ok_wanted ? "fmi2OK" : "an error");
        exit(2);
    }
}

#define OK(call) expect((call), 1, #call)
#define FAILS(call) expect((call), 0, #call)

/* ---- one life cycle ------------------------------------------------------------------------ */

static fmi2ValueReference in_r[MAX_VARS], out_r[MAX_VARS], out_b[MAX_VARS], par_s[MAX_VARS];
static int n_in_r, n_out_r, n_out_b, n_par_s;
static fmi2Real in_val[MAX_VARS], in_der[MAX_VARS], out_val[MAX_VARS];
static fmi2Integer in_order[MAX_VARS];
static fmi2Boolean out_bval[MAX_VARS];
static char resources[4200];
static char **overrides;
static int n_overrides;

/* name=value parameters (after the String parameters were set again) */
static void set_overrides(fmi2Component c) {
    for (int j = 0; j < n_overrides; j++) {
        const char *eq = strchr(overrides[j], '=');
        const Var *v = NULL;
        for (int k = 0; eq && k < n_vars; k++)
            if (strlen(vars[k].name) == (size_t)(eq - overrides[j]) &&
                strncmp(vars[k].name, overrides[j], (size_t)(eq - overrides[j])) == 0)
                v = &vars[k];
        if (!v) {
            fprintf(stderr, "memcheck_driver: %s: no such variable\n", overrides[j]);
            exit(1);
        }
        fmi2ValueReference vr = v->vr;
        if (v->type == 'R') {
            fmi2Real x = strtod(eq + 1, NULL);
            OK(fmi.SetReal(c, &vr, 1, &x));
        } else if (v->type == 'S') {
            fmi2String x = eq + 1;
            OK(fmi.SetString(c, &vr, 1, &x));
        } else {
            fmi2Integer x = atoi(eq + 1);
            OK(v->type == 'B' ? fmi.SetBoolean(c, &vr, 1, &x) : fmi.SetInteger(c, &vr, 1, &x));
        }
    }
}

static void set_inputs(fmi2Component c, double t) {
    for (int k = 0; k < n_in_r; k++) {
        in_val[k] = 1e-3 * sin(7.0 * t + k);
        in_der[k] = 7e-3 * cos(7.0 * t + k);
        in_order[k] = 1;
    }
    OK(fmi.SetReal(c, in_r, (size_t)n_in_r, in_val));
    OK(fmi.SetRealInputDerivatives(c, in_r, (size_t)n_in_r, in_order, in_der));
}

static void read_outputs(fmi2Component c) {
    OK(fmi.GetReal(c, out_r, (size_t)n_out_r, out_val));
    OK(fmi.GetBoolean(c, out_b, (size_t)n_out_b, out_bval));
    for (int k = 0; k < n_out_r; k++)
        if (!isfinite(out_val[k])) {
            fprintf(stderr, "memcheck_driver: cycle %d: output vr %u is not finite\n", cycle_no, out_r[k]);
            exit(2);
        }
}

static double steps(fmi2Component c, double t, int n, double h) {
    for (int k = 0; k < n; k++) {
        set_inputs(c, t);
        OK(fmi.DoStep(c, t, h, fmi2True));
        t += h;
        read_outputs(c);
    }
    return t;
}

static void initialize(fmi2Component c, int k) {
    OK(fmi.SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    OK(fmi.EnterInitializationMode(c));
    if (k % 100 != 99) set_overrides(c); /* first: a get in initialization mode initializes */
    if (n_par_s) { /* String parameters: read them, set them again (copies, frees) */
        fmi2String got[MAX_VARS];
        char *copies[MAX_VARS];
        OK(fmi.GetString(c, par_s, (size_t)n_par_s, got));
        for (int j = 0; j < n_par_s; j++) {
            copies[j] = malloc(strlen(got[j]) + 1);
            strcpy(copies[j], got[j]);
        }
        OK(fmi.SetString(c, par_s, (size_t)n_par_s, (const fmi2String *)copies));
        for (int j = 0; j < n_par_s; j++) free(copies[j]);
    }
    for (int j = 0; j < n_in_r; j++) in_val[j] = 1e-3 * sin((double)j + k);
    OK(fmi.SetReal(c, in_r, (size_t)n_in_r, in_val));
    read_outputs(c); /* outputs in initialization mode */
    OK(fmi.ExitInitializationMode(c));
}

static void cycle(const fmi2CallbackFunctions *cb, int k) {
    cycle_no = k;
    if (k % 10 == 3) { /* a refused instantiation must not leak */
        fmi2Component bad = fmi.Instantiate("bad", fmi2CoSimulation, "{not-the-guid}", resources, cb,
                                            fmi2False, fmi2False);
        n_calls++;
        if (bad) {
            fprintf(stderr, "memcheck_driver: a wrong GUID was accepted\n");
            exit(2);
        }
    }
    fmi2Component c = fmi.Instantiate("memcheck", fmi2CoSimulation, guid, resources, cb, fmi2False,
                                      k % 2 ? fmi2True : fmi2False);
    n_calls++;
    if (!c) {
        fprintf(stderr, "memcheck_driver: cycle %d: fmi2Instantiate returned NULL\n", k);
        exit(2);
    }
    const fmi2String cats[] = {"logAll"};
    OK(fmi.SetDebugLogging(c, k % 2 ? fmi2True : fmi2False, 1, cats));
    initialize(c, k);
    double h = 0.005, t = steps(c, 0.0, 10, h);

    /* FMU states: save, go on, save again into the same state, serialize, deserialize,
     * restore each, step from there */
    fmi2FMUstate s1 = NULL, s2 = NULL, s3 = NULL;
    OK(fmi.GetFMUstate(c, &s1));
    double t1 = t;
    t = steps(c, t, 3, h);
    OK(fmi.GetFMUstate(c, &s2));
    double t2 = t;
    OK(fmi.GetFMUstate(c, &s2)); /* into the existing state */
    size_t size = 0;
    OK(fmi.SerializedFMUstateSize(c, s2, &size));
    fmi2Byte *buf = malloc(size);
    OK(fmi.SerializeFMUstate(c, s2, buf, size));
    OK(fmi.DeSerializeFMUstate(c, buf, size, &s3));
    FAILS(fmi.DeSerializeFMUstate(c, buf, size / 2, &s3)); /* truncated: s3 stays */
    buf[size / 2] ^= 0x10;
    FAILS(fmi.DeSerializeFMUstate(c, buf, size, &s3));     /* corrupted */
    buf[size / 2] ^= 0x10;
    OK(fmi.DeSerializeFMUstate(c, buf, size, &s3));        /* into an existing state */
    free(buf);
    OK(fmi.SetFMUstate(c, s1));
    t = steps(c, t1, 2, h);
    OK(fmi.SetFMUstate(c, s3));
    t = steps(c, t2, 2, h);
    OK(fmi.FreeFMUstate(c, &s1));
    OK(fmi.FreeFMUstate(c, &s2));

    /* error paths that must not leak or touch memory they do not own */
    fmi2ValueReference bad_vr = 0xFFFFFFF0u;
    fmi2Real x;
    FAILS(fmi.GetReal(c, &bad_vr, 1, &x));
    FAILS(fmi.DoStep(c, t, 0.0, fmi2True));
    FAILS(fmi.DoStep(c, t + 1.0, h, fmi2True));
    if (n_in_r) {
        fmi2Real nan = NAN;
        OK(fmi.SetReal(c, in_r, 1, &nan));
        FAILS(fmi.DoStep(c, t, h, fmi2True));
        FAILS(fmi.GetReal(c, out_r, (size_t)n_out_r, out_val)); /* outputs cannot follow NaN */
        set_inputs(c, t);
    }
    t = steps(c, t, 2, h);
    OK(fmi.GetRealStatus(c, fmi2LastSuccessfulTime, &x));

    if (k % 4 == 1) { /* reset, initialize again, and restore a state saved before the reset */
        OK(fmi.Reset(c));
        initialize(c, k + 1);
        steps(c, 0.0, 3, h);
        OK(fmi.SetFMUstate(c, s3));
        steps(c, t2, 1, h);
    }
    OK(fmi.FreeFMUstate(c, &s3));
    if (k % 3 != 2) OK(fmi.Terminate(c));
    fmi.FreeInstance(c);
    n_calls++;
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: memcheck_driver <extracted FMU folder> [cycles [name=value ...]]\n");
        return 1;
    }
    const char *dir = argv[1];
    int cycles = argc > 2 ? atoi(argv[2]) : 1000;
    overrides = argv + 3;
    n_overrides = argc > 3 ? argc - 3 : 0;
    char path[4096];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    char *xml = read_file(path);
    if (!xml || !parse_description(xml)) {
        fprintf(stderr, "memcheck_driver: cannot read %s\n", path);
        free(xml);
        return 1;
    }
    free(xml);
    n_in_r = select_vars('R', "i", in_r);
    n_out_r = select_vars('R', "oc", out_r);
    n_out_b = select_vars('B', "o", out_b);
    n_par_s = select_vars('S', "p", par_s);
    snprintf(resources, sizeof resources, "file://%s/resources/", dir);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, identifier);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "memcheck_driver: %s\n", dlerror());
        return 1;
    }
#define LOAD(f) fmi.f = (fmi2##f##TYPE *)need(lib, "fmi2" #f)
    LOAD(Instantiate); LOAD(FreeInstance); LOAD(SetDebugLogging); LOAD(SetupExperiment);
    LOAD(EnterInitializationMode); LOAD(ExitInitializationMode); LOAD(Terminate); LOAD(Reset);
    LOAD(GetReal); LOAD(GetBoolean); LOAD(GetString); LOAD(SetReal); LOAD(SetInteger); LOAD(SetBoolean); LOAD(SetString);
    LOAD(SetRealInputDerivatives); LOAD(DoStep); LOAD(GetFMUstate); LOAD(SetFMUstate);
    LOAD(FreeFMUstate); LOAD(SerializedFMUstateSize); LOAD(SerializeFMUstate);
    LOAD(DeSerializeFMUstate); LOAD(GetRealStatus);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    for (int k = 0; k < cycles; k++) cycle(&cb, k);
    if (getenv("MEMCHECK_SELFTEST")) { /* tests/test_valgrind.py: are a leak and a bad read seen? */
        volatile char *leak = malloc(100), *small = malloc(8);
        leak[0] = small[8];
        free((void *)small);
    }
    printf("%s: %d cycles, %ld calls, %ld messages logged, %d variables (%d Real inputs, %d Real "
           "outputs)\n", identifier, cycles, n_calls, n_messages, n_vars, n_in_r, n_out_r);
    dlclose(lib);
    return 0;
}
