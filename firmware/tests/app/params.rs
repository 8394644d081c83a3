//! The PARAM protocol: list, read by name and index, set with validation, echo, persistence
//! across a reboot (a new App from the stored record).

use propsonar_dialect::params::{self as table, ALL};
use propsonar_dialect::propsonar::{
    MavMessage, MavParamType, PARAM_REQUEST_LIST_DATA, PARAM_REQUEST_READ_DATA,
};
use propsonar_firmware::Port;

use crate::only;
use crate::support::{param_set, Bench, Scene, SENSOR};

fn set(name: &str, value: f32) -> MavMessage {
    param_set(name, value, MavParamType::MAV_PARAM_TYPE_REAL32)
}

fn read_by_name(name: &str) -> MavMessage {
    MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        target_system: SENSOR.0,
        target_component: SENSOR.1,
        param_id: table::param_id_bytes(name).into(),
        param_index: -1,
    })
}

fn values(b: &mut Bench, port: Port) -> Vec<(String, f32, u16, u16)> {
    only!(b.take(port), PARAM_VALUE)
        .into_iter()
        .map(|(_, p)| {
            (
                p.param_id.to_str().expect("ascii").to_string(),
                p.param_value,
                p.param_index,
                p.param_count,
            )
        })
        .collect()
}

#[test]
fn request_list_returns_every_parameter_once_in_index_order() {
    let mut b = Bench::new();
    b.idle(20.0);
    b.take(Port::Usb);
    b.send(
        Port::Usb,
        &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: SENSOR.0,
            target_component: 0,
        }),
    );
    b.idle(200.0);
    let got = values(&mut b, Port::Usb);
    assert_eq!(got.len(), ALL.len());
    for (i, (name, value, index, count)) in got.iter().enumerate() {
        assert_eq!(name, ALL[i].name);
        assert_eq!((*index as usize, *count as usize), (i, ALL.len()));
        assert!(ALL[i].accepts(*value), "{name} = {value}");
    }
    let sysid = got.iter().find(|g| g.0 == "PSN_SYSID").expect("listed");
    assert_eq!(sysid.1, 1.0);
}

#[test]
fn read_by_name_and_by_index() {
    let mut b = Bench::new();
    b.send(Port::Telem, &read_by_name("PSN_MAX_DIST"));
    let i = table::index_of("PSN_COMPID").expect("in table");
    b.send(
        Port::Telem,
        &MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            target_system: SENSOR.0,
            target_component: SENSOR.1,
            param_id: [0u8; 16].into(),
            param_index: i as i16,
        }),
    );
    b.send(Port::Telem, &read_by_name("NOT_A_PARAM"));
    let got = values(&mut b, Port::Telem);
    assert_eq!(got.len(), 2, "unknown names get no answer: {got:?}");
    assert_eq!((got[0].0.as_str(), got[0].1), ("PSN_MAX_DIST", 2.0));
    assert_eq!((got[1].0.as_str(), got[1].1), ("PSN_COMPID", 158.0));
}

#[test]
fn set_is_validated_echoed_and_survives_a_reboot() {
    let mut b = Bench::new();
    b.send(Port::Telem, &set("PSN_MAX_DIST", 1.5));
    b.send(Port::Telem, &set("PSN_ORIENT", 2.0));
    b.send(Port::Telem, &set("PSN_METHOD", 7.0)); // out of range
    b.send(Port::Telem, &set("PSN_CSD_FRAMES", 4.5)); // not an integer
    b.send(Port::Telem, &set("PSN_CAL_STATE", 2.0)); // read-only
    b.send(Port::Telem, &set("PSN_BAUD", 921_600.0));
    let got = values(&mut b, Port::Telem);
    let echo: Vec<(&str, f32)> = got.iter().map(|g| (g.0.as_str(), g.1)).collect();
    assert_eq!(
        echo,
        [
            ("PSN_MAX_DIST", 1.5),
            ("PSN_ORIENT", 2.0),
            ("PSN_METHOD", 0.0),
            ("PSN_CSD_FRAMES", 6.0),
            ("PSN_CAL_STATE", 0.0),
            ("PSN_BAUD", 921_600.0)
        ]
    );
    // New limits and orientation are in the next DISTANCE_SENSOR; the baud waits for a reboot.
    b.play(&mut Scene::render(0.3, Some(1.0), 0.02, 31));
    let ds = only!(b.take(Port::Telem), DISTANCE_SENSOR);
    let last = &ds.last().expect("estimates").1;
    assert_eq!((last.max_distance, last.orientation as u8), (150, 2));
    assert_eq!(b.app.telem_baud(), 921_600);
    // Persisted once the sets stop (debounce), then a reboot restores the values.
    assert!(b.app.take_persist_request().is_none(), "written right after the burst, not per set");
    b.idle(600.0);
    let image = b.app.take_persist_request().expect("a record to write").to_vec();
    b.app.on_persisted(true);
    assert!(b.app.take_persist_request().is_none());
    let mut rebooted = Bench::with_stored(&image);
    rebooted.send(Port::Telem, &read_by_name("PSN_MAX_DIST"));
    rebooted.send(Port::Telem, &read_by_name("PSN_BAUD"));
    let got = values(&mut rebooted, Port::Telem);
    assert_eq!((got[0].1, got[1].1), (1.5, 921_600.0));
    assert_eq!(rebooted.app.telem_baud(), 921_600);
}

#[test]
fn a_failed_flash_write_is_retried() {
    let mut b = Bench::new();
    b.send(Port::Telem, &set("PSN_SENSOR_ID", 3.0));
    b.idle(600.0);
    assert!(b.app.take_persist_request().is_some());
    b.app.on_persisted(false);
    assert!(b.app.take_persist_request().is_none());
    b.idle(600.0);
    assert!(b.app.take_persist_request().is_some(), "retried after another debounce period");
}

#[test]
fn rate_parameter_changes_the_estimate_rate() {
    let mut b = Bench::new();
    b.send(Port::Telem, &set("PSN_RATE_HZ", 40.0));
    b.take(Port::Telem);
    b.play(&mut Scene::render(2.0, Some(1.0), 0.02, 32));
    let n = only!(b.take(Port::Telem), DISTANCE_SENSOR).len();
    // hop = 44116.875 / 40 = 1102 samples: 40 estimates per second (minus the first frame fill).
    assert!((76..=80).contains(&n), "{n} estimates in 2 s at PSN_RATE_HZ 40");
}

#[test]
fn parameters_for_someone_else_are_ignored() {
    let mut b = Bench::new();
    let mut other = set("PSN_MAX_DIST", 1.0);
    if let MavMessage::PARAM_SET(p) = &mut other {
        p.target_component = 1; // the autopilot
    }
    b.send(Port::Telem, &other);
    b.send(
        Port::Telem,
        &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 2,
            target_component: 0,
        }),
    );
    b.idle(100.0);
    assert!(values(&mut b, Port::Telem).is_empty());
    b.idle(600.0);
    assert!(b.app.take_persist_request().is_none());
}

#[test]
fn a_corrupt_or_blank_record_means_defaults() {
    let mut b = Bench::new();
    b.send(Port::Telem, &set("PSN_MAX_DIST", 1.2));
    b.idle(600.0);
    let mut image = b.app.take_persist_request().expect("record").to_vec();
    let mid = image.len() / 2;
    image[mid] ^= 0x40;
    for stored in [image.clone(), vec![0xFF; 4096], Vec::new()] {
        let mut r = Bench::with_stored(&stored);
        r.send(Port::Telem, &read_by_name("PSN_MAX_DIST"));
        assert_eq!(values(&mut r, Port::Telem)[0].1, 2.0);
    }
}

#[test]
fn frame_length_is_checked_now_and_applied_after_a_reboot() {
    let mut b = Bench::new();
    b.send(Port::Telem, &set("PSN_FRAME_LEN", 4096.0)); // in the table's range, above the firmware's 2048
    b.send(Port::Telem, &set("PSN_FRAME_LEN", 1000.0)); // not a power of two
    b.send(Port::Telem, &set("PSN_FRAME_LEN", 1024.0));
    let echo: Vec<f32> = values(&mut b, Port::Telem).iter().map(|g| g.1).collect();
    assert_eq!(echo, [2048.0, 2048.0, 1024.0]);
    assert_eq!(b.app.estimator().config().frame_len, 2048, "applies after a reboot");
    b.idle(600.0);
    let image = b.app.take_persist_request().expect("record").to_vec();
    let mut after = Bench::with_stored(&image);
    assert_eq!(after.app.estimator().config().frame_len, 1024);
    after.play(&mut Scene::render(1.0, Some(1.0), 0.02, 33));
    let st = only!(after.take(Port::Telem), PROPSONAR_STATUS);
    assert_eq!(st.last().expect("status").1.frame_len, 1024);
}
