//! The parameter table: names fit PARAM_VALUE.param_id, are unique, defaults are accepted,
//! INT32 values survive the C-cast float encoding, PARAM_SET values are checked, lookups work.

use propsonar_dialect::params::{self, ParamKind, ALL, PARAM_NAME_MAX_LEN};
use propsonar_dialect::propsonar::MavParamType;
use propsonar_dialect::DistanceSensorConfig;

#[test]
fn names_are_short_unique_ascii_and_prefixed() {
    for (i, def) in ALL.iter().enumerate() {
        assert!(def.name.len() <= PARAM_NAME_MAX_LEN, "{} is longer than 16", def.name);
        assert!(def.name.starts_with("PSN_"), "{}", def.name);
        assert!(
            def.name.bytes().all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_'),
            "{}",
            def.name
        );
        assert!(ALL[..i].iter().all(|other| other.name != def.name), "{} twice", def.name);
        assert_eq!(params::index_of(def.name), Some(i as u16));
    }
}

#[test]
fn defaults_are_within_their_ranges() {
    for def in &ALL {
        assert!(def.min <= def.max, "{}", def.name);
        assert!(def.accepts(def.default), "{} default {} refused", def.name, def.default);
        assert!(!def.accepts(def.max + 1.0), "{}", def.name);
        assert!(!def.accepts(f32::NAN), "{}", def.name);
        assert!(!def.description.is_empty(), "{}", def.name);
    }
}

#[test]
fn int32_parameters_refuse_fractions_and_round_trip_c_cast() {
    assert!(!params::FRAME_LEN.accepts(2048.5));
    assert_eq!(
        params::PARAM_ENCODING.bits(),
        131_072,
        "MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST"
    );
    for def in ALL.iter().filter(|d| d.kind == ParamKind::Int32) {
        for value in [def.min, def.default, def.max] {
            let wire = def.encode_value(value);
            assert_eq!(wire, value, "{}: C-cast keeps the integer", def.name);
            let expected = if def.read_only { None } else { Some(value) };
            assert_eq!(def.decode_set(wire), expected, "{}", def.name);
        }
        assert_eq!(def.decode_set(def.max + 1.0), None, "{}", def.name);
        assert_eq!(def.kind.mav_param_type(), MavParamType::MAV_PARAM_TYPE_INT32);
    }
    let real = params::MAX_DIST_M;
    assert_eq!(real.encode_value(2.5), 2.5);
    assert_eq!(real.kind.mav_param_type(), MavParamType::MAV_PARAM_TYPE_REAL32);
}

#[test]
fn lookup_by_param_id_handles_padding_and_full_length_names() {
    let id = params::MAX_DIST_M.param_id();
    assert_eq!(&id[..12], b"PSN_MAX_DIST");
    assert!(id[12..].iter().all(|&b| b == 0));
    assert_eq!(params::find(&id), Some(&params::MAX_DIST_M));
    assert_eq!(params::find(b"PSN_MAX_DIST"), Some(&params::MAX_DIST_M));
    assert_eq!(params::find(b"PSN_MAX_DISTANCE"), None);
    assert_eq!(params::find(b"RNGFND1_TYPE"), None);
    const { assert!(params::CAL_STATE.read_only) };
}

#[test]
fn distance_sensor_defaults_follow_the_parameters() {
    let c = DistanceSensorConfig::default();
    assert_eq!(c.min_distance_m, params::MIN_DIST_M.default);
    assert_eq!(c.max_distance_m, params::MAX_DIST_M.default);
    assert_eq!(params::PROP_POSITIONS.len(), 8, "dsp's MAX_PROPELLERS");
}
