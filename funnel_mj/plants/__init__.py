"""Plants: the Manutec r3 arm, URDF arms, the two-mass servo, ACC benchmark and slide; sensors."""
