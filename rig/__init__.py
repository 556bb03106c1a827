"""The rig: specs, simulation, rendering, datasets and scoring around the pipeline."""

__all__ = ["__version__"]

__version__ = "0.1.0"
