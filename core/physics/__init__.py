"""The physics: constitutive models, the weak form, loads and boundary conditions.

constitutive  the ``ConstitutiveModel`` interface and the linear-elastic plane-stress membrane
material_protocol  what a membrane material and a wrinkle model are (the plugin interfaces)
relaxation    the numerical tension-field relaxation of any membrane material
spatial       a plane model for a spatial membrane's 3 × 2 deformation gradient (QR)
prestress     an isotropic membrane force added to a model's second Piola force
assembly      vectorised assembly of the weak form over a quadrature rule
compiled      the compiled (numba) loops that fill the tangent into its node-pair pattern
parallel      how those loops share the work among threads, and the CSR structure they fill
loads         point forces, edge tractions and body forces as consistent nodal vectors
pressure      the follower pressure on a spatial membrane, its load stiffness and potential
boundary      essential boundary conditions as constraint rows (multipliers or penalty)
nitsche       Nitsche's method for essential conditions on boundary edges
references    closed-form tension-field solutions that results are checked against

The modules are imported by their full names (``tensionfield.physics.constitutive``); the
package re-exports nothing, so that importing one module does not import the others.
"""
