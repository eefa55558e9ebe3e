"""Baselines for ablations: the ``ncc`` raw-patch descriptor and the ``ecc`` image-registration
correspondence. Registered through the same entry points as any plugin."""
