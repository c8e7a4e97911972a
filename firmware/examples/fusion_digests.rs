//! The host's digests of the filters' reference run, in the format the
//! emulated board prints them (`scripts/qemu-check.sh` compares the two).
use gonio_firmware::fusion::{reference, Algorithm};

fn main() {
    for a in Algorithm::ALL {
        println!("{}", reference::digest(a, reference::UPDATES));
    }
}
