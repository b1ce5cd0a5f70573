"""Open finite-element cross-check of the stiffness model (issue 7; optional extra ``[fem]``)."""
