//! What the LEDs say in standalone mode, where there is no screen: the chest purple while
//! calibrating (the SPL's colour of its Calibration state), the ears filling with the views
//! taken, the eyes blue while working, green when the offsets are written, red when the
//! calibration was refused or failed. The result stays lit until the next calibration.

use crate::robot::lola::{Leds, Rgb};

/// Calibrating, `views` of `of` taken.
pub fn calibrating(views: usize, of: usize) -> Leds {
    Leds {
        chest: Rgb::PURPLE,
        eyes: Rgb::BLUE,
        ear_segments: (views * 10).checked_div(of).unwrap_or(0).min(10),
    }
}

/// The fit is running; the head is let go.
pub const FITTING: Leds = Leds {
    chest: Rgb::PURPLE,
    eyes: Rgb::BLUE,
    ear_segments: 10,
};

/// Written.
pub const DONE: Leds = Leds {
    chest: Rgb::OFF,
    eyes: Rgb::GREEN,
    ear_segments: 10,
};

/// Refused or failed: nothing written.
pub const FAILED: Leds = Leds {
    chest: Rgb::OFF,
    eyes: Rgb::RED,
    ear_segments: 0,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ears_fill_with_the_views() {
        assert_eq!(calibrating(0, 10).ear_segments, 0);
        assert_eq!(calibrating(3, 10).ear_segments, 3);
        assert_eq!(calibrating(5, 5).ear_segments, 10);
        assert_eq!(calibrating(1, 0).ear_segments, 0);
        assert_eq!(calibrating(3, 10).chest, Rgb::PURPLE);
    }
}
