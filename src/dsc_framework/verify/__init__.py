"""Verification, never in the control path: the paper's closed-form model
(:mod:`.appendix`) and model identities for any robot (:mod:`.checks`)."""
