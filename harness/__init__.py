"""truck-impact harness: runs the truck and road FMUs master-slave with fmpy and turns the
force histories into impact factors, tables and figures like the paper's."""
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# where the FMUs are: build/fmus, or TRUCK_IMPACT_FMU_DIR (e.g. build/fmus-sanitize)
FMU_DIR = Path(os.environ.get("TRUCK_IMPACT_FMU_DIR") or ROOT / "build" / "fmus").resolve()
TRUCKS = ("H20_44", "HS20_44")
