//! The parsers never panic, whatever bytes they are given: they return `Ok` or a typed error.

use std::path::Path;

use nav_grid::{MovingAiMap, RosMapMeta, Scenario, ros::decode_image};
use proptest::prelude::*;

fn meta() -> RosMapMeta {
    RosMapMeta::parse(
        "image: x.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        Path::new("x.yaml"),
    )
    .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn map_parser_total(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = MovingAiMap::parse(&text, Path::new("f.map"));
        let prefixed = format!("type octile\nheight 2\nwidth 3\nmap\n{text}");
        let _ = MovingAiMap::parse(&prefixed, Path::new("f.map"));
    }

    #[test]
    fn scen_parser_total(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = Scenario::parse(&text, Path::new("f.scen"));
        let _ = Scenario::parse(&format!("version 1\n{text}"), Path::new("f.scen"));
    }

    #[test]
    fn yaml_parser_total(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = RosMapMeta::parse(&text, Path::new("f.yaml"));
        let _ = RosMapMeta::parse(&format!("image: a.pgm\nresolution: {text}"), Path::new("f.yaml"));
    }

    #[test]
    fn image_decoder_total(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = decode_image(&bytes, &meta(), Path::new("f.pgm"));
        let mut pgm = b"P5\n3 2\n255\n".to_vec();
        pgm.extend_from_slice(&bytes);
        let _ = decode_image(&pgm, &meta(), Path::new("f.pgm"));
        let mut p2 = b"P2\n3 2\n".to_vec();
        p2.extend_from_slice(&bytes);
        let _ = decode_image(&p2, &meta(), Path::new("f.pgm"));
    }
}
