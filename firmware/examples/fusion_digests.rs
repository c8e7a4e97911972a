//! The host's digests of the filters' reference run, in the format the
//! emulated board prints them (`scripts/qemu-check.sh` compares the two).
use gonio_firmware::fusion::{reference, Algorithm};

fn main() {
    for a in Algorithm::ALL {
        let (hash, q) = reference::digest(a, 2000);
        let [w, x, y, z] = q.to_array().map(f32::to_bits);
        println!("digest {} {:016x} {:08x} {:08x} {:08x} {:08x}", a.name(), hash, w, x, y, z);
    }
}
