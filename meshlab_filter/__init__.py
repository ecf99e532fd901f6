"""CPUN shape completion as a PyMeshLab filter, on the same core as the Open3D adapter.

>>> import pymeshlab, meshlab_filter
>>> ms = pymeshlab.MeshSet()
>>> ms.load_new_mesh("bunny.ply")
>>> out = meshlab_filter.generate_cpun_shape_completion(ms, epochs=1000)
>>> ms.current_mesh().label()                  # 'bunny (CPUN completed)'
>>> ms.compute_selection_by_condition_per_vertex(condselect="q < 0.5")  # least confident
>>> meshlab_filter.print_filter_parameter_list("generate_cpun_shape_completion")

pymeshlab itself is imported on first use (``pip install 'o3d-cpun[meshlab]'``).
"""

from .errors import FilterParameterError, MeshSetError, UnknownFilterError
from .filter import (FILTER_NAME, completed_layer_label, generate_cpun_shape_completion,
                     import_pymeshlab, poisson_threads, surface_layer_label)
from .parameters import FilterOptions, FilterParameter, filter_parameters, resolve_parameters
from .registry import (apply_filter, filter_list, filter_parameter_list,
                       format_filter_parameter_list, print_filter_parameter_list)

__all__ = [
    "generate_cpun_shape_completion", "apply_filter", "filter_list",
    "print_filter_parameter_list", "filter_parameter_list", "format_filter_parameter_list",
    "filter_parameters", "resolve_parameters", "FilterParameter", "FilterOptions",
    "FILTER_NAME", "completed_layer_label", "surface_layer_label", "poisson_threads",
    "import_pymeshlab", "MeshSetError", "FilterParameterError", "UnknownFilterError",
]
