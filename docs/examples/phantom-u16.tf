# A transfer function for the large u16 head phantom (`brickcast generate --dtype u16
# --dims 1024,1024,768`, values 0..4095; `brickcast bench session` uses it): a faint skull,
# the brain's internal features visible. Opacities are low because rays cross ~1000 samples.
range 0 4095
0.00 0.00   0
0.12 0.00   0.2
0.20 0.001  0.45
0.26 0.0015 0.5
0.30 0.04   1.0
0.36 0.04   1.0
0.45 0.00   0.8
0.85 0.00   0.8
1.00 0.01   0.9
