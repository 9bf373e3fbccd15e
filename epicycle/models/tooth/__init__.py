"""Tooth contact physics, independent of any lumped model.

Involute geometry (:mod:`.geometry`), Hertzian line contact and load sharing (:mod:`.hertz`),
potential-energy mesh stiffness (:mod:`.tooth_stiffness`) and root cracks and spalls with
physical sizes (:mod:`.crack_spall`).
"""
