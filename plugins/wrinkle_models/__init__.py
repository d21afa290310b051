"""Wrinkle models (Roddeman, beta-continuous, slack-extended) as ConstitutiveModel plugins.

Filled by the finite-deformation issue; the package exists so the layout and registration are in
place from the start.
"""
