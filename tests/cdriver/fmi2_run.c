/* A minimal FMI 2.0 co-simulation master for tests/test_platforms.py: it loads an FMU's
 * shared library, runs it with constant inputs and prints outputs, so that the same
 * program, compiled for another platform, runs a cross-compiled binary (under qemu-user or
 * wine).
 *
 *   fmi2_run LIBRARY GUID STEPS STEPSIZE [VR=VALUE ...] [VR ...]
 *
 * VR=VALUE sets a Real input (before initialization and before every step); a bare VR is
 * a Real output printed after the last step, one per line, with 17 significant digits. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
static void *open_library(const char *path) { return (void *)LoadLibraryA(path); }
static void *symbol(void *lib, const char *name) { return (void *)GetProcAddress((HMODULE)lib, name); }
static const char *load_error(void) { return "LoadLibrary failed"; }
#else
#include <dlfcn.h>
static void *open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(void *lib, const char *name) { return dlsym(lib, name); }
static const char *load_error(void) { return dlerror(); }
#endif

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)category;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "%s [%d]: ", name, (int)status);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void *need(void *lib, const char *name) {
    void *f = symbol(lib, name);
    if (!f) { fprintf(stderr, "fmi2_run: %s not exported\n", name); exit(2); }
    return f;
}

#define CHECK(call) do { if ((call) > fmi2Warning) { \
    fprintf(stderr, "fmi2_run: %s failed\n", #call); return 3; } } while (0)

int main(int argc, char **argv) {
    if (argc < 5) { fprintf(stderr, "usage: fmi2_run LIBRARY GUID STEPS STEPSIZE [VR=VALUE] [VR]\n"); return 1; }
    void *lib = open_library(argv[1]);
    if (!lib) { fprintf(stderr, "fmi2_run: %s: %s\n", argv[1], load_error()); return 2; }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)need(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)need(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)need(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = (fmi2ExitInitializationModeTYPE *)need(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)need(lib, "fmi2SetReal");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)need(lib, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)need(lib, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)need(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)need(lib, "fmi2FreeInstance");

    int steps = atoi(argv[3]);
    double h = atof(argv[4]);
    int n = argc - 5, n_in = 0, n_out = 0;
    fmi2ValueReference *in_vr = calloc((size_t)n + 1, sizeof *in_vr), *out_vr = calloc((size_t)n + 1, sizeof *out_vr);
    double *in_val = calloc((size_t)n + 1, sizeof *in_val), *out_val = calloc((size_t)n + 1, sizeof *out_val);
    for (int k = 5; k < argc; k++) {
        char *eq = strchr(argv[k], '=');
        if (eq) { in_vr[n_in] = (fmi2ValueReference)strtoul(argv[k], NULL, 10); in_val[n_in++] = atof(eq + 1); }
        else out_vr[n_out++] = (fmi2ValueReference)strtoul(argv[k], NULL, 10);
    }
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("run", fmi2CoSimulation, argv[2], "file:///tmp", &cb, fmi2False, fmi2False);
    if (!c) { fprintf(stderr, "fmi2_run: fmi2Instantiate failed\n"); return 3; }
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(enter(c));
    if (n_in) CHECK(set_real(c, in_vr, (size_t)n_in, in_val));
    CHECK(leave(c));
    for (int k = 0; k < steps; k++) {
        if (n_in) CHECK(set_real(c, in_vr, (size_t)n_in, in_val));
        CHECK(do_step(c, k * h, h, fmi2True));
    }
    if (n_out) CHECK(get_real(c, out_vr, (size_t)n_out, out_val));
    for (int k = 0; k < n_out; k++) printf("%.17g\n", out_val[k]);
    terminate(c);
    free_instance(c);
    return 0;
}
