//! The one `--smooth` grammar of `generate` and `motion`: [`Smoothing`]'s short names.

use gesture_core::postprocess::Smoothing;

/// Parses a `--smooth` value (`none`, `ma5`, `maN`, `ma:N`, `euro`,
/// `euro:FREQ:MINCUT:BETA:DCUT`, `savgol`, `savgol:WINDOW:ORDER`).
pub fn parse(text: &str) -> Result<Smoothing, String> {
    text.parse::<Smoothing>().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_short_names_parse() {
        assert_eq!(parse("none"), Ok(Smoothing::None));
        assert_eq!(
            parse("savgol"),
            Ok(Smoothing::Savgol {
                window: 9,
                order: 3
            })
        );
        assert_eq!(parse("ma5"), parse("ma:5"));
        assert!(parse("euro").is_ok() && parse("wobble").is_err());
    }
}
