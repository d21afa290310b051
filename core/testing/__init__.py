"""Reusable checks for plugin authors: the contract suite and small fixtures.

contract      the approximant, constitutive-model and integrator contracts, as checks and classes
membranes     the material and wrinkle-model contracts (``MaterialContract``, ...)
fixtures      small discretisations (grid and scattered nodes on a rectangle)
"""
