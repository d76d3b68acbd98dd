"""Verification, never in the control path: the paper's closed-form model
(:mod:`.appendix`), model identities for any robot (:mod:`.checks`, with
:mod:`.energy` and :mod:`.inertia`), the model as text (:mod:`.describe`:
summary, frame placements) and a cross-check against MuJoCo (:mod:`.mujoco`)."""
