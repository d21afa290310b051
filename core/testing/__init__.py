"""Reusable checks for plugin authors: the contract suite and small fixtures.

contract      the approximant, constitutive-model and integrator contracts, as checks and classes
membranes     the material and wrinkle-model contracts (``MaterialContract``, ...)
fixtures      small discretisations (grid and scattered nodes on a rectangle)

This package and ``fixtures`` import without pytest.  ``contract`` and ``membranes`` hold pytest
test classes and use ``pytest.raises``, so they need pytest (``pip install pytest``, or
``pip install 'tensionfield[test]'``) and say so on import where it is missing.
"""

from __future__ import annotations


def import_pytest(module: str):
    """pytest, or an ``ImportError`` that names ``module`` and says how to install it."""
    try:
        import pytest
    except ImportError as missing:
        raise ImportError(
            f"{module} needs pytest (its contract suites are pytest test classes): "
            f"pip install pytest, or pip install 'tensionfield[test]'") from missing
    return pytest
