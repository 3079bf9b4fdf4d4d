//! The paper's own tables (Pentium-II, 1999), quoted beside ours.

pub(super) const PAPER_T1: &str = "| Optimisation | Paper (300 MHz Pentium-II) |
|---|---|
| Replace floating point with integer | 4 to 6 times faster |
| Using MMX | 0% faster (Pentium-II), 60–80% faster (Pentium) |
| Hand-coded address generation | up to 15% |
| Caching (ray groups) | no obvious overall improvement |
";

pub(super) const PAPER_T2: &str = "Total time (s) to load a 2 MB data set (128³) with different macro-voxel sizes; start-up overhead in parentheses.

| Macro-voxel | 0 0 1 | 1 0 0 | 1 1 1 | 0.3 −0.8 0.4 |
|---|---|---|---|---|
| 128³ | 0.33 (0.33) | 0.33 (0.33) | 0.33 (0.33) | 0.33 (0.33) |
| 64³ | 0.30 (0.070) | 0.39 (0.071) | 0.40 (0.070) | 0.36 (0.070) |
| 32³ | 0.30 (0.020) | 0.37 (0.020) | 0.60 (0.030) | 0.79 (0.044) |
| 16³ | 0.34 (0.039) | 0.48 (0.042) | 3.25 (0.037) | 3.40 (0.039) |
| 8³ | 0.25 (0.038) | 0.51 (0.038) | 3.25 (0.037) | 3.50 (0.035) |
| 4³ | 0.28 (0.018) | 0.93 (0.016) | 4.20 (0.025) | 4.90 (0.040) |
";

pub(super) const PAPER_T3: &str = "Rendering time (s), PII 300 MHz: conventional / optimal bound, and data-driven.

| View | CThead (2 MB, 64² image) conv/bound | data | Lobster (4 MB, 128²) conv/bound | data | Brain (8 MB, 128²) conv/bound | data |
|---|---|---|---|---|---|---|
| 0 0 1 | 1.33/1.10 | 1.10 | 2.97/2.43 | 2.60 | 5.63/4.36 | 4.78 |
| 1 1 1 | 1.01/0.75 | 0.91 | 2.49/1.90 | 2.07 | 4.86/3.59 | 3.88 |
| 0 0 1, every other pixel | 0.61/0.33 | 0.46 | 1.3/0.79 | 0.92 | 2.43/1.33 | 1.60 |
| 1 1 1, every other pixel | 0.56/0.33 | 0.58 | 1.3/0.80 | 1.17 | 3.37/1.33 | 2.10 |
";

pub(super) const PAPER_T4: &str = "| View | CThead data | CThead program | Lobster data | Lobster program | Brain data | Brain program |
|---|---|---|---|---|---|---|
| 0 0 1 | 1.10 | 1.25 | 2.33 | 2.34 | 4.78 | 4.80 |
| 1 1 1 | 0.91 | 1.40 | 2.07 | 2.74 | 3.88 | 4.98 |
";

pub(super) const PAPER_T5: &str = "128³ data set.

| Ray group | 0 0 1 | 1 1 1 |
|---|---|---|
| 128×128 (whole image) | 1.10 | 0.99 |
| 64×64 | 1.31 | 1.15 |
| 32×32 | 1.42 | 1.23 |
| 16×16 | 1.46 | 1.23 |
";

pub(super) const PAPER_T6: &str = "256³ data set.

| Memory | 0 0 1 | 1 1 1 |
|---|---|---|
| 1 MB | 8.74 | 8.02 |
| 2 MB | 8.80 | 8.09 |
| 4 MB | 8.90 | 8.22 |
| 8 MB | 9.10 | 8.67 |
| 16 MB | 8.80 | 8.64 |
";
