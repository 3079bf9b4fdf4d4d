# CThead (u16, 0..3272): an opaque bone window. Soft tissue (s < 0.35) is fully transparent;
# bone (s >= 0.40, about 1300 and above) is fully opaque, so rays stop at the skull's surface.
range 0 3272
0.00 0.0  0
0.35 0.0  0.6
0.40 1.0  0.9
1.00 1.0  1
