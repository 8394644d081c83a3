//! The copies of common.xml (and the standard.xml and minimal.xml it includes) in
//! message_definitions/ are byte-identical to the mavlink crate's, licence included: update them
//! together with the mavlink-core version.

use crate::upstream::{mavlink_crate_definitions, our_definitions};

#[test]
fn copied_xml_matches_the_mavlink_crate() {
    let upstream = mavlink_crate_definitions();
    for file in ["common.xml", "standard.xml", "minimal.xml"] {
        let ours = std::fs::read(our_definitions().join(file)).expect("our copy");
        let theirs = std::fs::read(upstream.join(file)).expect("mavlink crate's copy");
        assert!(
            ours == theirs,
            "message_definitions/{file} drifted from {}: copy it again",
            upstream.join(file).display()
        );
    }
}

#[test]
fn the_licence_travels_with_the_copies() {
    // upstream = <crate>/mavlink/message_definitions/v1.0; COPYING sits in <crate>/mavlink
    let upstream = mavlink_crate_definitions();
    let licence = upstream.parent().and_then(|p| p.parent()).expect("mavlink dir").join("COPYING");
    let ours = std::fs::read(our_definitions().join("COPYING")).expect("our COPYING");
    assert_eq!(ours, std::fs::read(&licence).expect("mavlink COPYING"), "{}", licence.display());
}
