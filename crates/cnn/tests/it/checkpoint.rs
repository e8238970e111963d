//! Checkpoints: a round trip reproduces the outputs bit for bit; truncated, corrupt, foreign
//! and mismatched files give an error naming the file, never a panic.

use nav_cnn::{Network, checkpoint};
use proptest::prelude::*;

use crate::network::reference;
use crate::rand_vec;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("nav-cnn-ck-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn round_trip_is_exact() {
    let mut net = Network::new(&reference(), 7).unwrap();
    let p = tmp("rt.safetensors");
    checkpoint::save(&net, &p, &[("step", "12".into())]).unwrap();
    let mut c = checkpoint::load(&p).unwrap();
    assert_eq!(c.metadata["step"], "12");
    let x = rand_vec(net.input_len(), 1);
    assert_eq!(
        net.forward(&x, &[], 1).to_vec(),
        c.network.forward(&x, &[], 1).to_vec()
    );
    let mut other = Network::new(&reference(), 8).unwrap();
    checkpoint::load_into(&mut other, &p).unwrap();
    assert_eq!(
        net.forward(&x, &[], 1).to_vec(),
        other.forward(&x, &[], 1).to_vec()
    );
}

#[test]
fn same_network_and_metadata_give_the_same_bytes() {
    // Many metadata entries: HashMap iteration orders differ between maps, the bytes must not.
    let net = Network::new(&reference(), 7).unwrap();
    let extra: Vec<(&str, String)> = ["a", "b", "c", "d", "e", "f", "g", "h"]
        .iter()
        .map(|k| (*k, format!("value of {k}")))
        .collect();
    let first = checkpoint::to_bytes(&net, &extra);
    let header = u64::from_le_bytes(first[..8].try_into().unwrap()) as usize;
    let text = std::str::from_utf8(&first[8..8 + header]).unwrap();
    let (a, h) = (text.find("\"a\":").unwrap(), text.find("\"h\":").unwrap());
    assert!(a < h, "metadata keys sorted: {text}");
    for _ in 0..20 {
        assert_eq!(checkpoint::to_bytes(&net, &extra), first);
    }
    let p = tmp("canonical.safetensors");
    std::fs::write(&p, &first).unwrap();
    let c = checkpoint::load(&p).unwrap();
    assert_eq!(c.metadata["h"], "value of h");
}

#[test]
fn truncated_corrupt_and_mismatched_files_are_errors() {
    let net = Network::new(&reference(), 7).unwrap();
    let bytes = checkpoint::to_bytes(&net, &[]);
    let p = tmp("bad.safetensors");
    for cut in [0, 7, 100, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let e = checkpoint::load(&p).unwrap_err().to_string();
        assert!(e.contains("bad.safetensors"), "{e}");
    }
    std::fs::write(&p, b"not a checkpoint at all").unwrap();
    assert!(checkpoint::load(&p).is_err());
    // A different model description: load_into refuses.
    let mut cfg = reference();
    cfg.aux_inputs = 5;
    let mut other = Network::new(&cfg, 0).unwrap();
    std::fs::write(&p, &bytes).unwrap();
    let e = checkpoint::load_into(&mut other, &p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("differs"), "{e}");
    let e = checkpoint::load(&tmp("missing.safetensors"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.safetensors"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600), flip in any::<usize>()) {
        let _ = checkpoint::from_bytes(&bytes, std::path::Path::new("x.safetensors"), 0);
        let net = Network::new(&crate::network::reference(), 1).unwrap();
        let mut good = checkpoint::to_bytes(&net, &[]);
        let i = flip % good.len().min(4096);
        good[i] ^= 0x5a;
        let _ = checkpoint::from_bytes(&good, std::path::Path::new("x.safetensors"), 0);
    }
}
