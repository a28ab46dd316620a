"""The bundled VPEC-Net checkpoints (``{gripper}_{variant}.pt``), shipped as package data."""
