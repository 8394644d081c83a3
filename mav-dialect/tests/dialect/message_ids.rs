//! The custom message ids collide with nothing in common.xml, ardupilotmega.xml or all.xml (each
//! with its includes) as shipped by the mavlink crate, and match the generated code.

use propsonar_dialect::propsonar::{PROPSONAR_DELAY_SERIES_DATA, PROPSONAR_STATUS_DATA};
use propsonar_dialect::{MessageData, PROPSONAR_DELAY_SERIES_ID, PROPSONAR_STATUS_ID};

use crate::upstream::{mavlink_crate_definitions, message_ids, our_definitions};

const CUSTOM: [(u32, &str); 2] = [(53_100, "PROPSONAR_STATUS"), (53_101, "PROPSONAR_DELAY_SERIES")];

#[test]
fn custom_ids_are_free_in_common_ardupilotmega_and_all() {
    let upstream = mavlink_crate_definitions();
    for dialect in ["common.xml", "ardupilotmega.xml", "all.xml"] {
        let ids = message_ids(&upstream, dialect);
        assert!(
            ids.len() > 200,
            "{dialect}: read only {} messages from {}",
            ids.len(),
            upstream.display()
        );
        for (id, name) in CUSTOM {
            assert!(!ids.contains_key(&id), "{name} id {id} is taken in {dialect}: {:?}", ids[&id]);
            assert!(
                ids.values().flatten().all(|(n, _)| n != name),
                "{name} is a message name in {dialect}"
            );
        }
    }
}

#[test]
fn our_dialect_has_each_id_once_and_the_custom_ones_as_declared() {
    let ids = message_ids(&our_definitions(), "propsonar.xml");
    for (id, defs) in &ids {
        // the same message may be repeated by an included file (AUTOPILOT_VERSION is in both
        // standard.xml and common.xml), but one id must never name two messages
        assert!(defs.iter().all(|(name, _)| *name == defs[0].0), "id {id} is ambiguous: {defs:?}");
    }
    for (id, name) in CUSTOM {
        assert_eq!(ids[&id][0].0, name);
        assert_eq!(ids[&id][0].1, "propsonar.xml");
    }
    assert_eq!(PROPSONAR_STATUS_ID, CUSTOM[0].0);
    assert_eq!(PROPSONAR_DELAY_SERIES_ID, CUSTOM[1].0);
    assert_eq!(<PROPSONAR_STATUS_DATA as MessageData>::NAME, CUSTOM[0].1);
    assert_eq!(<PROPSONAR_DELAY_SERIES_DATA as MessageData>::NAME, CUSTOM[1].1);
    assert!(ids.contains_key(&132), "DISTANCE_SENSOR comes from common.xml");
}
