"""Plants: the Manutec r3 arm, the two-mass servo, URDF arms, the ACC benchmark; sensors."""
