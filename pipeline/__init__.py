"""The algorithm under test: pure functions on numpy arrays and small dataclasses.

It never reads files, never sees what only the simulator knows, and never imports ``rig``.
Each stage is a submodule, imported by name (``from pipeline.pose import fit_joint``); the
package itself defines nothing else.
"""

__all__ = [
    "bounds",
    "camera",
    "edges",
    "envelope",
    "features",
    "occlusion",
    "pose",
    "sections",
    "silhouettes",
]
