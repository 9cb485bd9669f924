//! Zhang–Suen thinning with scikit-image's lookup table.

use garmentflow_types::Mask;

/// scikit-image's `_fast_skeletonize` lookup table, indexed by the neighbour code
/// `NW·1 + N·2 + NE·4 + E·8 + SE·16 + S·32 + SW·64 + W·128`: 1 = deletable in pass 1,
/// 2 = deletable in pass 2, 3 = deletable in both, 0 = never.
/// The test suite checks it against the table extracted from scikit-image's source.
pub const LUT: [u8; 256] = LUT_VALUES;

include!("lut_values.rs");

// Interior pixels (all eight neighbours set) must never be deletable: the thinning below only
// revisits pixels that have a clear neighbour.
const _: () = assert!(LUT[255] == 0);

/// Skeletonises a binary mask exactly as scikit-image's `skeletonize` does in 2-D: the image is
/// padded by one clear pixel, then rounds of pass 1 and pass 2 run until a round deletes nothing.
/// Within a pass every pixel is judged on the image as it was at the start of that pass.
///
/// Only pixels that touch the background are ever judged (an interior pixel has code 255 and is
/// never deletable), and the work is confined to the mask's bounding box, so the cost grows with
/// the region's perimeter times its thickness rather than with the image size.
pub fn skeletonize(mask: &Mask) -> Mask {
    let mut out = Mask::empty(mask.width, mask.height);
    let Some((u0, v0, u1, v1)) = mask.bounding_box() else { return out };
    let (bw, bh) = ((u1 - u0 + 1) as usize, (v1 - v0 + 1) as usize);
    let pw = bw + 2; // padded width
    let mut img = vec![0u8; pw * (bh + 2)];
    let w = mask.width as usize;
    for r in 0..bh {
        let src = &mask.data[(v0 as usize + r) * w + u0 as usize..][..bw];
        img[(r + 1) * pw + 1..][..bw].copy_from_slice(src);
    }

    let code = |img: &[u8], i: usize| -> usize {
        img[i - pw - 1] as usize
            | (img[i - pw] as usize) << 1
            | (img[i - pw + 1] as usize) << 2
            | (img[i + 1] as usize) << 3
            | (img[i + pw + 1] as usize) << 4
            | (img[i + pw] as usize) << 5
            | (img[i + pw - 1] as usize) << 6
            | (img[i - 1] as usize) << 7
    };
    let neighbours = [pw + 1, pw, pw - 1, 1];

    // The border list: set pixels that have at least one clear neighbour.
    let mut listed = vec![false; img.len()];
    let mut border: Vec<usize> = Vec::new();
    for i in 0..img.len() {
        if img[i] != 0 && code(&img, i) != 255 {
            listed[i] = true;
            border.push(i);
        }
    }

    let mut doomed = Vec::new();
    loop {
        let mut removed = false;
        for pass in [1u8, 2u8] {
            doomed.clear();
            doomed.extend(border.iter().copied().filter(|&i| {
                let entry = LUT[code(&img, i)];
                entry == 3 || entry == pass
            }));
            if doomed.is_empty() {
                continue;
            }
            removed = true;
            for &i in &doomed {
                img[i] = 0;
            }
            for &i in &doomed {
                for d in neighbours {
                    for n in [i - d, i + d] {
                        if img[n] != 0 && !listed[n] {
                            listed[n] = true;
                            border.push(n);
                        }
                    }
                }
            }
            border.retain(|&i| img[i] != 0);
        }
        if !removed {
            break;
        }
    }

    for r in 0..bh {
        let dst = &mut out.data[(v0 as usize + r) * w + u0 as usize..][..bw];
        dst.copy_from_slice(&img[(r + 1) * pw + 1..][..bw]);
    }
    out
}
