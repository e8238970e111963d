//! Every ROS map in `shared/data/rosmaps` loads to exactly the occupied / free / unknown pixel
//! counts of `shared/data/README.md` §2.1 (trinary, the YAML's thresholds).

use nav_grid::{Cell, load_ros_map, save_ros_map};

/// (folder, yaml, width, height, resolution, occupied, free, unknown) from the data README.
type Expected = (
    &'static str,
    &'static str,
    usize,
    usize,
    f64,
    usize,
    usize,
    usize,
);
const MAPS: &[Expected] = &[
    (
        "aws_small_warehouse",
        "map.yaml",
        1536,
        1504,
        0.02,
        14173,
        585573,
        1710398,
    ),
    (
        "aws_bookstore",
        "map.yaml",
        384,
        384,
        0.05,
        4954,
        61884,
        80618,
    ),
    (
        "aws_small_house",
        "map.yaml",
        500,
        500,
        0.05,
        3442,
        63021,
        183537,
    ),
    (
        "nav2_warehouse",
        "warehouse.yaml",
        1006,
        1674,
        0.03,
        30951,
        1422292,
        230801,
    ),
    ("nav2_depot", "depot.yaml", 604, 307, 0.05, 5947, 179481, 0),
    (
        "nav2_tb3_sandbox",
        "tb3_sandbox.yaml",
        384,
        384,
        0.05,
        870,
        7903,
        138683,
    ),
    (
        "turtlebot3_world",
        "map.yaml",
        384,
        384,
        0.05,
        795,
        7939,
        138722,
    ),
    (
        "turtlebot3_house",
        "turtlebot3_house.yaml",
        384,
        384,
        0.05,
        3192,
        37692,
        106572,
    ),
    (
        "willow_garage_2010",
        "willow-2010-02-18-0.10.yaml",
        566,
        608,
        0.10,
        544,
        109207,
        234377,
    ),
    (
        "pal_office_7th_floor",
        "map.yaml",
        1863,
        1885,
        0.025,
        46219,
        1390794,
        2074742,
    ),
    ("pal_office", "map.yaml", 520, 469, 0.05, 13459, 230421, 0),
    (
        "pal_small_office",
        "map.yaml",
        204,
        297,
        0.05,
        2613,
        54689,
        3286,
    ),
    (
        "pal_hospital",
        "map.yaml",
        511,
        1145,
        0.05,
        56277,
        450659,
        78159,
    ),
    (
        "mit_building_31",
        "building_31.yaml",
        693,
        648,
        0.05,
        17553,
        431063,
        448,
    ),
    (
        "mit_stata_basement",
        "stata_basement.yaml",
        1730,
        1300,
        0.0504,
        18384,
        310278,
        1920338,
    ),
    ("lse_arena", "lse_arena.yaml", 80, 60, 0.05, 345, 4455, 0),
];

#[test]
fn every_ros_map_loads_with_documented_counts() {
    let Some(dir) = crate::data("rosmaps") else {
        return;
    };
    let folders = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(
        folders,
        MAPS.len(),
        "a map folder is not covered by this test"
    );
    for &(folder, yaml, w, h, res, occ, free, unk) in MAPS {
        let (g, meta) = load_ros_map(dir.join(folder).join(yaml)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((g.width(), g.height()), (w, h), "{folder}");
        assert_eq!(meta.resolution, res, "{folder}");
        let c = g.counts();
        assert_eq!(
            (c.occupied, c.free, c.unknown),
            (occ, free, unk),
            "{folder}"
        );
    }
}

#[test]
fn image_rows_are_flipped_so_row_zero_is_bottom() {
    let Some(dir) = crate::data("rosmaps") else {
        return;
    };
    let path = dir.join("lse_arena/lse_arena.pgm");
    let img = image::open(&path).unwrap().to_luma8();
    let (g, _) = load_ros_map(dir.join("lse_arena/lse_arena.yaml")).unwrap();
    let h = g.height();
    for y in 0..h {
        for x in 0..g.width() {
            let v = img.get_pixel(x as u32, y as u32).0[0];
            let want = if v <= 89 {
                Cell::Occupied
            } else if v >= 206 {
                Cell::Free
            } else {
                Cell::Unknown
            };
            assert_eq!(g.get(x as i64, (h - 1 - y) as i64), Some(want));
        }
    }
}

#[test]
fn save_and_reload_round_trips() {
    let Some(dir) = crate::data("rosmaps") else {
        return;
    };
    let (g, _) = load_ros_map(dir.join("pal_small_office/map.yaml")).unwrap();
    let tmp = std::env::temp_dir().join(format!("nav-grid-rt-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let yaml = tmp.join("office.yaml");
    save_ros_map(&g, &yaml).unwrap();
    let (back, meta) = load_ros_map(&yaml).unwrap();
    assert_eq!(back, g);
    assert_eq!(meta.origin, g.origin());
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn missing_image_and_bad_yaml_are_typed_errors() {
    let tmp = std::env::temp_dir().join(format!("nav-grid-bad-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let yaml = tmp.join("m.yaml");
    std::fs::write(&yaml, "image: nowhere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let e = load_ros_map(&yaml).unwrap_err().to_string();
    assert!(
        e.contains("m.yaml") && e.contains("image") && e.contains("nowhere.pgm"),
        "{e}"
    );
    std::fs::write(tmp.join("t.pgm"), b"P5\n4 4\n255\n\x00\x00").unwrap();
    std::fs::write(&yaml, "image: t.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let e = load_ros_map(&yaml).unwrap_err().to_string();
    assert!(e.contains("t.pgm") && e.contains("decode"), "{e}");
    std::fs::write(&yaml, "image: t.pgm\nresolution: 0\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let e = load_ros_map(&yaml).unwrap_err().to_string();
    assert!(e.contains("resolution"), "{e}");
    std::fs::remove_dir_all(&tmp).unwrap();
}
