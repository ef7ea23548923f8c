"""nhtrack.derive: the symbolic room. SymPy in, CasADi functions and C out.

Run ``python -m derive --out generated`` (``make derive``) to regenerate ``generated/``.
"""
