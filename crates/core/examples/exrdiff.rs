//! Prints where two linear EXR images differ: means over an 8×8 grid of tiles, as ratios, and
//! the relative RMSE of 4×4-pixel tile means (robust to the reference's own per-pixel noise).
//! `cargo run --release -p penumbra-core --example exrdiff -- test.exr reference.exr`
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let a = penumbra_core::image_io::read_exr(std::path::Path::new(&args[1])).expect("read test");
    let b = penumbra_core::image_io::read_exr(std::path::Path::new(&args[2])).expect("read reference");
    let (w, h) = (a.width as usize, a.height as usize);
    let tiles = 8;
    let (mut ta, mut tb) = (0f64, 0f64);
    for ty in 0..tiles {
        let mut line = String::new();
        for tx in 0..tiles {
            let (mut sa, mut sb) = (0f64, 0f64);
            for y in ty * h / tiles..(ty + 1) * h / tiles {
                for x in tx * w / tiles..(tx + 1) * w / tiles {
                    for c in 0..3 {
                        sa += f64::from(a.rgb[(y * w + x) * 3 + c]);
                        sb += f64::from(b.rgb[(y * w + x) * 3 + c]);
                    }
                }
            }
            ta += sa;
            tb += sb;
            line += &format!("{:6.3}/{:<6.3} ", sa / sb.max(1e-9), sb / ((w * h * 3 / tiles / tiles) as f64));
        }
        println!("{line}");
    }
    let (mut se, mut mean, mut count) = (0f64, 0f64, 0f64);
    for ty in 0..h / 4 {
        for tx in 0..w / 4 {
            for c in 0..3 {
                let (mut sa, mut sb) = (0f64, 0f64);
                for y in ty * 4..ty * 4 + 4 {
                    for x in tx * 4..tx * 4 + 4 {
                        sa += f64::from(a.rgb[(y * w + x) * 3 + c]) / 16.0;
                        sb += f64::from(b.rgb[(y * w + x) * 3 + c]) / 16.0;
                    }
                }
                se += (sa - sb) * (sa - sb);
                mean += sb;
                count += 1.0;
            }
        }
    }
    println!("4x4-tile relative RMSE: {:.4}", (se / count).sqrt() / (mean / count));
    let n = (w * h * 3) as f64;
    println!("whole image: test/reference = {:.4} (means {:.5} / {:.5})", ta / tb, ta / n, tb / n);
}
