# LIDC2 chest CT (u8, windowed to 0..255): an opaque bone window. Lung, air and soft tissue
# (s < 0.5, values below 128) are fully transparent; bone (s >= 0.6, 153 and above) is fully
# opaque, so rays stop at the ribs, spine and sternum.
range 0 255
0.00 0.0  0
0.50 0.0  0.6
0.60 1.0  0.9
1.00 1.0  1
