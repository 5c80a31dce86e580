use super::*;

#[test]
fn sized_defaults_are_the_defaults_from_the_reference_size_up() {
    for (w, h) in [(640, 480), (752, 480), (1226, 370), (1920, 1080)] {
        assert_eq!(Config::for_image(w, h), Config::default(), "{w}x{h}");
    }
    let c = Config::for_image(320, 240);
    assert!(c.validate().is_ok());
    // 16x12 cells of 20 px against 22x16 of 30 px at 640x480
    assert_eq!(c.grid_cell_px, 20);
    assert_eq!(c.init_min_features, 33);
    assert_eq!(c.svo_min_tracked, 49);
    assert_eq!(c.svo_max_tracked, 98);
    assert_eq!(c.min_tracked, 14);
    assert!((c.init_min_disparity_px - 12.5).abs() < 1e-9);
    assert_eq!(c.klt_max_residual, Config::default().klt_max_residual);
    // tiny frames stay valid: counts keep their floor
    let t = Config::for_image(64, 48);
    assert!(t.validate().is_ok());
    assert_eq!(t.init_min_features, 8);
}

#[test]
fn set_by_name_validates() {
    extern crate std;
    use std::string::ToString;
    let mut c = Config::default();
    c.set("min_tracked", 55.0).unwrap();
    assert_eq!(c.min_tracked, 55);
    c.set("huber_px", 2.5).unwrap();
    assert_eq!(c.huber_px, 2.5);
    assert!(c.set("min_tracked", -1.0).is_err());
    assert!(c.set("min_tracked", 1.5).is_err());
    assert!(c.set("grid_cell_px", 21.0).is_err());
    c.set("grid_cell_min_px", 25.0).unwrap();
    assert_eq!(c.detection_cell(20), 25);
    assert_eq!(c.detection_cell(35), 35);
    c.set("grid_cell_px", 20.0).unwrap();
    assert_eq!(c.default_detection_cell(), 25);
    assert_eq!(
        c.set("grid_cell_min_px", 21.0).unwrap_err().to_string(),
        "grid_cell_min_px = 21: must be 0 or one of the grid cell sizes 20, 25, 30, 35, 40"
    );
    c.set("grid_cell_min_px", 0.0).unwrap();
    assert_eq!(c.detection_cell(20), 20);
    assert_eq!(c.default_detection_cell(), 20);
    assert_eq!(c.set("no_such_field", 1.0), Err(ConfigError::UnknownName));
    for f in Config::FIELDS {
        let mut d = Config::default();
        assert!(
            d.set(f, 0.0).is_ok()
                || d.set(f, 30.0).is_ok()
                || d.set(f, 3.0).is_ok()
                || d.set(f, 1.0).is_ok()
                || d.set(f, 5.0).is_ok(),
            "{f}"
        );
    }
}

/// The error says which field, the value given and what is allowed, so
/// a command line can tell `min_tracked=-5` from `grid_cell_px=31`.
#[test]
fn refused_values_carry_field_value_and_allowed_range() {
    extern crate std;
    use std::string::ToString;
    let mut c = Config::default();
    let e = c.set("min_tracked", -5.0).unwrap_err();
    assert_eq!(
        e,
        ConfigError::OutOfRange {
            field: "min_tracked",
            value: -5.0,
            allowed: Allowed::Integer { min: 0, max: 65535 }
        }
    );
    assert_eq!(
        e.to_string(),
        "min_tracked = -5: must be a whole number in 0..=65535"
    );
    // the grid sizes, then the range checks of validate: each reports
    // the value given
    for (name, value, text) in [
        (
            "grid_cell_px",
            31.0,
            "grid_cell_px = 31: must be one of the grid cell sizes 20, 25, 30, 35, 40",
        ),
        (
            "max_features",
            5.0,
            "max_features = 5: must be a whole number in 8..=400",
        ),
        (
            "klt_max_residual",
            1e300,
            "klt_max_residual = 1e300: must be a finite number",
        ),
        (
            "huber_px",
            0.0,
            "huber_px = 0: must be a finite number above 0",
        ),
        (
            "klt_top_level",
            4.0,
            "klt_top_level = 4: must be a whole number in 0..=3",
        ),
    ] {
        assert_eq!(c.set(name, value).unwrap_err().to_string(), text);
    }
    // refused values leave the configuration as it was
    assert_eq!(c, Config::default());
    // and the VO's own error stays the one it was
    assert_eq!(Error::from(e), Error::InvalidConfig);
}
