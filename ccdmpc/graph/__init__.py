"""Declaring graph-based models: vertices, edges, components, connections, design scaling.

The objects in this package are plain, immutable declarations (data). Nothing here
evaluates a model; :func:`ccdmpc.graph.system.SystemBuilder.build` freezes a declaration
into a numeric :class:`ccdmpc.model.GraphModel`.
"""

from ccdmpc.graph.component import Component
from ccdmpc.graph.design import Affine, DesignVariable, Inverse, Proportional, Scaling
from ccdmpc.graph.elements import Edge, External, Vertex
from ccdmpc.graph.nonlinear import Nonlinear
from ccdmpc.graph.system import Connection, SystemBuilder

__all__ = [
    "Affine",
    "Component",
    "Connection",
    "DesignVariable",
    "Edge",
    "External",
    "Inverse",
    "Nonlinear",
    "Proportional",
    "Scaling",
    "SystemBuilder",
    "Vertex",
]
