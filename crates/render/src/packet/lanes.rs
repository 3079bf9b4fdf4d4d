//! The packet kernel, written once as a macro over lane primitives that each instruction-set
//! module (`avx2.rs`, `avx512.rs`) defines, and expanded there with its target feature.

/// The packet kernel, written once over a small set of lane primitives (`F` f32 lanes, `I`
/// i32 lanes, `M` lane masks) that each instruction-set module defines.
macro_rules! packet_kernel {
    ($feat:literal, reuse: $reuse:literal) => {
        /// # Safety
        /// The CPU supports the module's target features; `k.data` holds the brick's padded
        /// box (at least `k.g.len` voxels) and the brick has a halo ≥ 1; `k.lut` points at
        /// `LUT_SIZE + 1` entries of four f32 for the table shades.
        #[target_feature(enable = $feat)]
        pub(super) unsafe fn run<const TY: u8, const SH: u8>(
            k: &Kernel,
            items: &mut [Tracked],
            ids: &[u32],
            exits: &mut Vec<(u32, Exit)>,
        ) {
            // Corner reuse only where every ray runs along one axis (orthographic views along
            // z or y): a separate copy of the kernel, so that the others' code is unchanged.
            let along_axis = |a: usize, b: usize| {
                ids.iter().all(|&i| {
                    let d = items[i as usize].ray.d;
                    d[a] == 0.0 && d[b] == 0.0
                })
            };
            let reuse = $reuse && ids.len() > N && (along_axis(0, 1) || along_axis(0, 2));
            // SAFETY: forwarded to the caller.
            unsafe {
                if reuse {
                    run_in::<TY, SH, true>(k, items, ids, exits)
                } else {
                    run_in::<TY, SH, false>(k, items, ids, exits)
                }
            }
        }

        /// [`run`], with corner reuse where `RE`.
        ///
        /// # Safety
        /// As for [`run`].
        #[target_feature(enable = $feat)]
        unsafe fn run_in<const TY: u8, const SH: u8, const RE: bool>(
            k: &Kernel,
            items: &mut [Tracked],
            ids: &[u32],
            exits: &mut Vec<(u32, Exit)>,
        ) {
            use crate::lut::LUT_SIZE;
            use crate::ray::TERMINATION_ALPHA;
            let g = &k.g;
            // Lane state between runs of the inner loop.
            let mut ox = [0f32; N];
            let mut oy = [0f32; N];
            let mut oz = [0f32; N];
            let mut dx = [0f32; N];
            let mut dy = [0f32; N];
            let mut dz = [0f32; N];
            let mut kk = [0i32; N];
            let mut ke = [0i32; N];
            let mut k0 = [0i32; N];
            let mut c0 = [0f32; N];
            let mut c1 = [0f32; N];
            let mut c2 = [0f32; N];
            let mut al = [0f32; N];
            let mut mx = [0f32; N];
            let mut mn = [0f32; N];
            let mut bx = [0i32; N];
            let mut by = [0i32; N];
            let mut bz = [0i32; N];
            let mut kt = [0i32; N];
            let mut id = [0u32; N];
            let mut valid: u32 = 0;
            let mut next = 0usize;
            macro_rules! fill {
                ($j:expr) => {
                    let j = $j;
                    if next < ids.len() {
                        let t = &items[ids[next] as usize];
                        id[j] = ids[next];
                        next += 1;
                        ox[j] = t.ray.o[0];
                        oy[j] = t.ray.o[1];
                        oz[j] = t.ray.o[2];
                        dx[j] = t.ray.d[0];
                        dy[j] = t.ray.d[1];
                        dz[j] = t.ray.d[2];
                        kk[j] = t.st.k as i32;
                        ke[j] = t.ray.k_end as i32;
                        k0[j] = t.st.k as i32;
                        c0[j] = t.st.c[0];
                        c1[j] = t.st.c[1];
                        c2[j] = t.st.c[2];
                        al[j] = t.st.a;
                        mx[j] = t.st.max;
                        mn[j] = t.st.min;
                        valid |= 1 << j;
                    } else {
                        kk[j] = 0;
                        ke[j] = 0;
                        valid &= !(1u32 << j);
                    }
                };
            }
            for j in 0..N {
                fill!(j);
            }
            let lo = [isplat(g.lo[0]), isplat(g.lo[1]), isplat(g.lo[2])];
            let core = [
                isplat(g.core[0] as i32),
                isplat(g.core[1] as i32),
                isplat(g.core[2] as i32),
            ];
            let (sy, sz) = (isplat(g.sy as i32), isplat(g.sz as i32));
            let base = isplat(g.base as i32);
            // Gather offsets of the rows (y, z) = 00, 10, 01, 11, in elements of the gather
            // scale: bytes for u8 (starting two bytes early), voxels for 16-bit types.
            let early = if TY == U8 { -2 } else { 0 };
            let off = [
                isplat(early),
                isplat(g.sy as i32 + early),
                isplat(g.sz as i32 + early),
                isplat((g.sy + g.sz) as i32 + early),
            ];
            let f256 = fsplat(256.0);
            let half = fsplat(0.5);
            let wmask = isplat(255);
            let scale = fsplat(k.scale);
            let bias = fsplat(k.bias);
            let zero = fsplat(0.0);
            let one = fsplat(1.0);
            let ta = fsplat(TERMINATION_ALPHA);
            // The largest f32 below 1: `x > below_one` is `x ≥ 1`.
            let below_one = fsplat(1.0 - f32::EPSILON / 2.0);
            let one_i = isplat(1);
            let zmax = isplat(k.zero_max);
            let att_step = fsplat(k.att_step);
            let neg_att = fsplat(k.neg_attenuation);
            let lut_n = fsplat(LUT_SIZE as f32);
            let lut_last = isplat(LUT_SIZE as i32 - 1);
            let data = k.data;
            let use_cells = k.use_cells;
            let cwords = wload(&k.cells);
            let (cnx, cnxy) = (isplat(k.cell_n[0]), isplat(k.cell_n[1]));
            let i31 = isplat(31);
            let zero_i = isplat(0);
            let eight = isplat(CELL as i32);
            let m512 = fsplat(0.5 / 256.0);
            let big = fsplat(1.0e9);
            let hi = [
                iadd(lo[0], core[0]),
                iadd(lo[1], core[1]),
                iadd(lo[2], core[2]),
            ];
            const REFILL_AT: usize = N / 2;
            // Corner reuse (see the module doc): the four row words `u` of every lane were
            // read at element `pi` of the data (`NOWHERE`: not known); `along` is the axis
            // every valid lane's ray runs along (`ALONG_Z`, `ALONG_Y`) or `ALONG_NONE`.
            const ALONG_NONE: u8 = 0;
            const ALONG_Z: u8 = 1;
            const ALONG_Y: u8 = 2;
            let nowhere = isplat(i32::MIN);
            let mut pi = nowhere;
            let (mut u0, mut u1, mut u2, mut u3) = (zero_i, zero_i, zero_i, zero_i);
            let mut along_was = ALONG_NONE;
            while valid != 0 {
                let (vox, voy, voz) = (fload(&ox), fload(&oy), fload(&oz));
                let (vdx, vdy, vdz) = (fload(&dx), fload(&dy), fload(&dz));
                let mut vk = iload(&kk);
                let vke = iload(&ke);
                let (mut v0, mut v1, mut v2) = (fload(&c0), fload(&c1), fload(&c2));
                let (mut va, mut vmx, mut vmn) = (fload(&al), fload(&mx), fload(&mn));
                // Lanes still inside the brick; lanes that became opaque, and the sample
                // index after their last sample; where leaving lanes left. Opacity never
                // feeds `act`: the next iteration's positions and loads then depend on the
                // sample index alone, not on this iteration's loads and compositing, so
                // iterations overlap in the CPU. An opaque lane composites nothing more
                // and is retired at the next refill.
                let mut act = valid;
                let mut term_bits = 0u32;
                let mut vkt = vk;
                let (mut vbx, mut vby, mut vbz) = (isplat(0), isplat(0), isplat(0));
                // Refilling costs a round trip through memory, so while rays are waiting
                // the packet runs on until REFILL_AT of its lanes have stopped.
                let waiting = next < ids.len();
                // Leaping through empty cells: |1/d| per lane; lanes whose sample index came
                // from a leap, with the index and cell they leapt from.
                let inv = if use_cells {
                    [
                        fabs(fdiv(one, vdx)),
                        fabs(fdiv(one, vdy)),
                        fabs(fdiv(one, vdz)),
                    ]
                } else {
                    [zero; 3]
                };
                let dpos = [fgt(vdx, zero), fgt(vdy, zero), fgt(vdz, zero)];
                // Rays along an axis move from cell to cell along it only, so a step's corner
                // rows are the last step's (same cell) or half of them (the next cell).
                let along = if RE {
                    let moves = |v: F| mbits(fgt(fabs(v), zero)) & valid;
                    let (mx_, my_, mz_) = (moves(vdx), moves(vdy), moves(vdz));
                    if mx_ | my_ == 0 && mz_ != 0 {
                        ALONG_Z
                    } else if mx_ | mz_ == 0 && my_ != 0 {
                        ALONG_Y
                    } else {
                        ALONG_NONE
                    }
                } else {
                    ALONG_NONE
                };
                if along != along_was {
                    // `u`'s rows are ordered per axis (below): what was read is not known.
                    pi = nowhere;
                    along_was = along;
                }
                // Rows in `u`'s order, the near pair first along the axis: for z (00, 10, 01,
                // 11), for y (00, 01, 10, 11); `sa` the step between the two pairs.
                let (uoff, sa) = if along == ALONG_Y {
                    ([off[0], off[2], off[1], off[3]], sy)
                } else {
                    (off, sz)
                };
                let neg_sa = isub(zero_i, sa);
                let mut jumped = 0u32;
                let (mut vk_prev, mut vci_prev) = (vk, zero_i);
                loop {
                    let vm = mfrom(act);
                    let kf = cvt(vk);
                    let px = fadd(vox, fmul(kf, vdx));
                    let py = fadd(voy, fmul(kf, vdy));
                    let pz = fadd(voz, fmul(kf, vdz));
                    let qx = cvtt(fadd(fmul(px, f256), half));
                    let qy = cvtt(fadd(fmul(py, f256), half));
                    let qz = cvtt(fadd(fmul(pz, f256), half));
                    let (ex, ey, ez) = (srai8(qx), srai8(qy), srai8(qz));
                    let rx = isub(ex, lo[0]);
                    let ry = isub(ey, lo[1]);
                    let rz = isub(ez, lo[2]);
                    let inside = mand(mand(ltu(rx, core[0]), ltu(ry, core[1])), ltu(rz, core[2]));
                    let mut live = mand(mand(inside, lti(vk, vke)), vm);
                    let mut lb = mbits(live);
                    let mut term = 0u32;
                    // Cells: `emp` = lanes whose sample lies in an empty cell.
                    let (mut ci, mut emp, mut bad) = (zero_i, 0u32, 0u32);
                    if use_cells {
                        ci = iadd(iadd(srli3(rx), imul(srli3(ry), cnx)), imul(srli3(rz), cnxy));
                        let w = permute(cwords, srli5(ci));
                        emp = mbits(ieq(iand(srlv(w, iand(ci, i31)), one_i), one_i));
                        if jumped != 0 {
                            // A lane that leapt must have landed in the cell it leapt from:
                            // then, coordinates being monotone in k, every sample it passed
                            // over was in that empty cell too. Otherwise it goes back to the
                            // sample after the one it leapt from.
                            bad = jumped & !(lb & mbits(ieq(ci, vci_prev)));
                            if bad != 0 {
                                vk = iblend(mfrom(bad), vk, iadd(vk_prev, one_i));
                                lb &= !bad;
                                live = mfrom(lb);
                            }
                            jumped = 0;
                        }
                    }
                    // Packets whose samples all lie in empty cells skip the loads: their
                    // samples add exactly nothing.
                    let all_empty = use_cells && lb != 0 && emp & lb == lb;
                    if all_empty {
                        // Nothing to composite.
                    } else if lb != 0 {
                        let i = iadd(iadd(rx, imul(ry, sy)), iadd(imul(rz, sz), base));
                        // Lanes without a sample read the brick's first core voxel.
                        let i = iblend(live, base, i);
                        let (wx, wy, wz) = (iand(qx, wmask), iand(qy, wmask), iand(qz, wmask));
                        // The loads' bounds: every lane's `i` is the address of a base voxel in
                        // the core (live lanes) or of the first core voxel (the others), so with the
                        // row offsets every gathered word lies in the padded box, which the
                        // data fills (the caller's guarantee): for 16-bit voxels the word at
                        // `i + sy + sz` ends at voxel `i + sy + sz + 1 < len`; for 8-bit voxels
                        // the word starts two bytes early, at `i − 2 ≥ 0` (halo ≥ 1 makes
                        // `i ≥ 1 + sy + sz`), and ends at byte `i + sy + sz + 1`.
                        let (g0, g1, g2, g3) = if along == ALONG_NONE {
                            // SAFETY: the rows of `i`, in bounds (above).
                            unsafe {
                                (
                                    gather::<TY>(data, iadd(i, off[0])),
                                    gather::<TY>(data, iadd(i, off[1])),
                                    gather::<TY>(data, iadd(i, off[2])),
                                    gather::<TY>(data, iadd(i, off[3])),
                                )
                            }
                        } else {
                            // Live lanes that stay in their cell (`d = 0`), move to the next
                            // pair of rows (`d = sa`) or the previous (`d = −sa`); a pair is
                            // loaded unless every live lane has it from the last step.
                            let d = isub(i, pi);
                            let same = mbits(ieq(d, zero_i)) & lb;
                            if same != lb {
                                let fwd = ieq(d, sa);
                                let back = ieq(d, neg_sa);
                                // The pairs loaded: `uoff` holds the same four row offsets as
                                // `off` (reordered), so the words are those above.
                                if same | (mbits(fwd) & lb) == lb {
                                    u0 = iblend(fwd, u0, u2);
                                    u1 = iblend(fwd, u1, u3);
                                    // SAFETY: rows of `i`, in bounds (above).
                                    (u2, u3) = unsafe {
                                        (
                                            gather::<TY>(data, iadd(i, uoff[2])),
                                            gather::<TY>(data, iadd(i, uoff[3])),
                                        )
                                    };
                                } else if same | (mbits(back) & lb) == lb {
                                    u2 = iblend(back, u2, u0);
                                    u3 = iblend(back, u3, u1);
                                    // SAFETY: rows of `i`, in bounds (above).
                                    (u0, u1) = unsafe {
                                        (
                                            gather::<TY>(data, iadd(i, uoff[0])),
                                            gather::<TY>(data, iadd(i, uoff[1])),
                                        )
                                    };
                                } else {
                                    // SAFETY: rows of `i`, in bounds (above).
                                    (u0, u1, u2, u3) = unsafe {
                                        (
                                            gather::<TY>(data, iadd(i, uoff[0])),
                                            gather::<TY>(data, iadd(i, uoff[1])),
                                            gather::<TY>(data, iadd(i, uoff[2])),
                                            gather::<TY>(data, iadd(i, uoff[3])),
                                        )
                                    };
                                }
                            }
                            // Lanes without a sample may now hold other rows than `i`'s.
                            pi = iblend(live, nowhere, i);
                            if along == ALONG_Y {
                                (u0, u2, u1, u3)
                            } else {
                                (u0, u1, u2, u3)
                            }
                        };
                        let (n0, n1) = split::<TY>(g0);
                        let (n2, n3) = split::<TY>(g1);
                        let (n4, n5) = split::<TY>(g2);
                        let (n6, n7) = split::<TY>(g3);
                        let m = imax(
                            imax(imax(n0, n1), imax(n2, n3)),
                            imax(imax(n4, n5), imax(n6, n7)),
                        );
                        // Only when some lane's sample can contribute (see the module doc).
                        if mbits(mand(live, igt(m, zmax))) != 0 {
                            // Lanes that take this sample: live and not yet opaque (only
                            // emission–absorption lanes become opaque).
                            // From MIP on every live lane composites (done MIP and minip
                            // lanes change nothing).
                            let comp = if SH >= MIP {
                                live
                            } else {
                                mandn(live, fgt(va, ta))
                            };
                            let (c00, c10, c01, c11) = if TY == U8 {
                                (
                                    iadd(slli8(n0), imul(isub(n1, n0), wx)),
                                    iadd(slli8(n2), imul(isub(n3, n2), wx)),
                                    iadd(slli8(n4), imul(isub(n5, n4), wx)),
                                    iadd(slli8(n6), imul(isub(n7, n6), wx)),
                                )
                            } else {
                                (
                                    iadd(slli6(n0), srai2(imul(isub(n1, n0), wx))),
                                    iadd(slli6(n2), srai2(imul(isub(n3, n2), wx))),
                                    iadd(slli6(n4), srai2(imul(isub(n5, n4), wx))),
                                    iadd(slli6(n6), srai2(imul(isub(n7, n6), wx))),
                                )
                            };
                            let cy0 = iadd(c00, srai8(imul(isub(c10, c00), wy)));
                            let cy1 = iadd(c01, srai8(imul(isub(c11, c01), wy)));
                            let q = iadd(cy0, srai8(imul(isub(cy1, cy0), wz)));
                            let s = fmin(fmax(fadd(fmul(cvt(q), scale), bias), zero), one);
                            if SH == MIP {
                                vmx = fblend(comp, vmx, fmax(vmx, s));
                            } else if SH == MINIP {
                                vmn = fblend(comp, vmn, fmin(vmn, s));
                            } else if SH == AMIP {
                                // The attenuated sum in c0; the scalar kernel's operations in
                                // its order, `exp` by `exp.rs`'s steps lane by lane.
                                v0 = fblend(comp, v0, fadd(v0, fmul(s, att_step)));
                                let x = fmul(neg_att, fsub(v0, one));
                                let x = fmin(fmax(x, fsplat(EXP_LO)), fsplat(EXP_HI));
                                let ni = cvtr(fmul(x, fsplat(LOG2E)));
                                let n = cvt(ni);
                                let r = fsub(fsub(x, fmul(n, fsplat(LN2_HI))), fmul(n, fsplat(LN2_LO)));
                                let mut p = fsplat(EXP_C[4]);
                                p = fadd(fmul(p, r), fsplat(EXP_C[3]));
                                p = fadd(fmul(p, r), fsplat(EXP_C[2]));
                                p = fadd(fmul(p, r), fsplat(EXP_C[1]));
                                p = fadd(fmul(p, r), fsplat(EXP_C[0]));
                                p = fadd(fmul(p, r), one);
                                p = fadd(fmul(p, r), one);
                                let e = fmul(p, fbits(slli23(iadd(ni, isplat(127)))));
                                vmx = fblend(comp, vmx, fmax(vmx, fmul(s, e)));
                            } else if SH == AVERAGE {
                                // The sum in c0, the count in the opacity lane.
                                v0 = fblend(comp, v0, fadd(v0, s));
                                va = fblend(comp, va, fadd(va, one));
                            } else if SH == LINEAR {
                                let t = fmul(fsub(one, va), s);
                                v0 = fblend(comp, v0, fadd(v0, fmul(t, s)));
                                va = fblend(comp, va, fadd(va, t));
                            } else {
                                let t = fmul(s, lut_n);
                                let li = imin(cvtt(t), lut_last);
                                let f = fsub(t, cvt(li));
                                let e4 = iadd(iadd(li, li), iadd(li, li));
                                let lut = k.lut;
                                macro_rules! entry {
                                                    ($c:expr) => {{
                                                        // SAFETY: the table has LUT_SIZE + 1 entries of four f32
                                                        // (the caller's guarantee) and 0 ≤ li ≤ LUT_SIZE − 1, so
                                                        // word 4·li + 4 + c ≤ 4·LUT_SIZE + 3 is inside it.
                                                        let (a, b) = unsafe {
                                                            (
                                                                fgather(lut.add($c), e4),
                                                                fgather(lut.add(4 + $c), e4),
                                                            )
                                                        };
                                                        fadd(a, fmul(fsub(b, a), f))
                                                    }};
                                                }
                                if SH == ADD_GREY || SH == ADD_RGB {
                                    // Additive: each channel's own (1 − C), as the scalar
                                    // kernel's `AdditiveGreyOp` / `AdditiveRgbOp`.
                                    let e0 = entry!(0);
                                    let e1 = entry!(1);
                                    v0 = fblend(comp, v0, fadd(v0, fmul(fsub(one, v0), e1)));
                                    if SH == ADD_RGB {
                                        let (e2, e3) = (entry!(2), entry!(3));
                                        v1 = fblend(comp, v1, fadd(v1, fmul(fsub(one, v1), e2)));
                                        v2 = fblend(comp, v2, fadd(v2, fmul(fsub(one, v2), e3)));
                                    }
                                    va = fblend(comp, va, fadd(va, fmul(fsub(one, va), e0)));
                                } else {
                                    let t = fsub(one, va);
                                    let e0 = entry!(0);
                                    v0 = fblend(comp, v0, fadd(v0, fmul(t, entry!(1))));
                                    if SH == TRGB {
                                        v1 = fblend(comp, v1, fadd(v1, fmul(t, entry!(2))));
                                        v2 = fblend(comp, v2, fadd(v2, fmul(t, entry!(3))));
                                    }
                                    va = fblend(comp, va, fadd(va, fmul(t, e0)));
                                }
                            }
                            if SH < MIP {
                                let newly = mand(comp, fgt(va, ta));
                                vkt = iblend(newly, vkt, iadd(vk, one_i));
                                term = mbits(newly);
                            } else if SH == MIP || SH == MINIP {
                                // Done once the maximum reaches 1 (the minimum 0): no later
                                // sample can change it. Lanes done earlier keep stepping and
                                // change nothing; they are not counted again.
                                let done = if SH == MIP {
                                    fgt(vmx, below_one)
                                } else {
                                    mandn(live, fgt(vmn, zero))
                                };
                                let newly = mandn(mand(live, done), mfrom(term_bits));
                                vkt = iblend(newly, vkt, iadd(vk, one_i));
                                term = mbits(newly);
                            }
                        }
                    }
                    if lb != 0 {
                        let step = iadd(vk, one_i);
                        let leap = lb & emp;
                        if leap != 0 {
                            // Samples until the base voxel leaves the cell, per axis:
                            // (face − 1/512 − p)/d, less one sample of margin; the landing
                            // is checked exactly on the next iteration.
                            macro_rules! t {
                                ($r:expr, $a:expr, $p:expr) => {{
                                    let clo = iadd(lo[$a], slli3(srli3($r)));
                                    let chi = imin(iadd(clo, eight), hi[$a]);
                                    let face = fsub(cvt(iblend(dpos[$a], clo, chi)), m512);
                                    fmin(fmul(fabs(fsub(face, $p)), inv[$a]), big)
                                }};
                            }
                            let tx = t!(rx, 0, px);
                            let ty = t!(ry, 1, py);
                            let tz = t!(rz, 2, pz);
                            let jump = isub(cvtt(fmin(fmin(tx, ty), tz)), one_i);
                            let target = imin(iadd(vk, jump), isub(vke, one_i));
                            let jm = leap & mbits(igt(target, step));
                            if jm != 0 {
                                let m = mfrom(jm);
                                vk_prev = iblend(m, vk_prev, vk);
                                vci_prev = iblend(m, vci_prev, ci);
                                jumped = jm;
                                vk = iblend(live, vk, step);
                                vk = iblend(m, vk, target);
                            } else {
                                vk = iblend(live, vk, step);
                            }
                        } else {
                            vk = iblend(live, vk, step);
                        }
                    }
                    let left = mfrom(act & !lb & !bad);
                    vbx = iblend(left, vbx, ex);
                    vby = iblend(left, vby, ey);
                    vbz = iblend(left, vbz, ez);
                    term_bits |= term;
                    act &= lb | bad;
                    let stopped = (valid & !act) | term_bits;
                    if stopped == valid || (waiting && stopped.count_ones() as usize >= REFILL_AT) {
                        break;
                    }
                }
                istore(&mut kt, vkt);
                istore(&mut bx, vbx);
                istore(&mut by, vby);
                istore(&mut bz, vbz);
                let events = (valid & !act) | term_bits;
                istore(&mut kk, vk);
                fstore(&mut c0, v0);
                fstore(&mut c1, v1);
                fstore(&mut c2, v2);
                fstore(&mut al, va);
                fstore(&mut mx, vmx);
                fstore(&mut mn, vmn);
                // Lanes still marching keep their place: their state is reloaded as stored.
                let mut ev = events;
                while ev != 0 {
                    let j = ev.trailing_zeros() as usize;
                    ev &= ev - 1;
                    let t = &mut items[id[j] as usize];
                    let opaque = term_bits & (1 << j) != 0;
                    let k_now = if opaque { kt[j] } else { kk[j] } as u32;
                    t.st.samples += k_now - k0[j] as u32;
                    t.st.c = [c0[j], c1[j], c2[j]];
                    t.st.a = al[j];
                    t.st.max = mx[j];
                    t.st.min = mn[j];
                    let e = if opaque {
                        t.st.k = t.ray.k_end;
                        Exit::Finished
                    } else {
                        t.st.k = k_now;
                        if k_now >= t.ray.k_end {
                            Exit::Finished
                        } else {
                            Exit::Leave([bx[j], by[j], bz[j]])
                        }
                    };
                    exits.push((id[j], e));
                    fill!(j);
                }
            }
        }

        /// Four bytes at element `i` of the gather's scale (bytes for u8, voxels otherwise).
        ///
        /// # Safety
        /// As for the gathers: every lane's four bytes lie in the data.
        #[inline]
        #[target_feature(enable = $feat)]
        unsafe fn gather<const TY: u8>(data: *const u8, i: I) -> I {
            // SAFETY: forwarded to the caller.
            unsafe {
                if TY == U8 {
                    gather1(data, i)
                } else {
                    gather2(data, i)
                }
            }
        }

        /// The two x-adjacent voxels of a gathered word, as i32.
        #[inline]
        #[target_feature(enable = $feat)]
        fn split<const TY: u8>(w: I) -> (I, I) {
            match TY {
                U8 => (iand(srli16(w), isplat(0xff)), srli24(w)),
                U16 => (iand(w, isplat(0xffff)), srli16(w)),
                _ => (srai16(slli16(w)), srai16(w)),
            }
        }
    };
}
