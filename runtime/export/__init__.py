"""The C export: the self-contained embedded bundle of ``make c-export``.

``python -m runtime.export --dest DIR`` (:func:`main`) or :func:`export` copies the
generated controller C (double and float), the plant C of the example, the API and
example of ``embedded/`` into ``DIR`` and writes its ``nhtrack_layout.h`` and README
(see ``_bundle``, the one module here).

Reads only files (``generated/`` and ``embedded/``): may import the ``generated``
package and :mod:`runtime.control`; never ``runtime.sim`` or ``runtime.studies``
(``tests/test_layout.py``), and no SymPy.
"""

from runtime.export._bundle import (
    CONTROLLER,
    CONTROLLER_LIN,
    DOMAIN,
    EMBEDDED_DIR,
    EMBEDDED_FILES,
    GENERATED_DIR,
    PARAMS_SPEC,
    PLANT,
    ExportError,
    c_ident,
    export,
    layout_header,
    main,
    params_header,
    read_params_spec,
)

__all__ = ["CONTROLLER", "CONTROLLER_LIN", "DOMAIN", "EMBEDDED_DIR", "EMBEDDED_FILES",
           "GENERATED_DIR", "PARAMS_SPEC", "PLANT", "ExportError", "c_ident", "export",
           "layout_header", "main", "params_header", "read_params_spec"]
