//! What the UR driver reads from the controller over RTDE: a stream of packages (framing), the
//! reply that sets up the output recipe, data packages decoded with that recipe into the arm's
//! state, and text messages (the controller's replies to programs: errors, popups). The first
//! package is taken as the recipe reply, as the driver's handshake does.
#![no_main]

use garmentflow_drivers::rtde::{kind, read_package, TextMessage};
use garmentflow_drivers::ur::recipe_from_reply;
use garmentflow_drivers::UrState;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut stream = std::io::Cursor::new(data);
    let Ok(reply) = read_package(&mut stream) else { return };
    let recipe = recipe_from_reply(&reply.payload).ok();
    while let Ok(p) = read_package(&mut stream) {
        match (p.kind, &recipe) {
            (kind::DATA_PACKAGE, Some((id, types))) if p.payload.first() == Some(id) => {
                if let Ok(state) = UrState::from_data(types, &p.payload[1..]) {
                    let _ = state.fault();
                }
            }
            (kind::TEXT_MESSAGE, _) => {
                let _ = TextMessage::decode(&p.payload);
            }
            _ => {}
        }
    }
});
