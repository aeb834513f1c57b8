"""Independent numpy/scipy reference of the truck models of docs/model.md (used by tests only)."""

from .truck_reference import TruckReference, jenkins_rate, load_parameters

__all__ = ["TruckReference", "jenkins_rate", "load_parameters"]
