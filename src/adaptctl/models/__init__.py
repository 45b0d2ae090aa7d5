"""Plant models and their input-output descriptions for the controller."""
