//! Prints a preset's configuration as JSON: `cargo run --example print_preset -- trinity-demo`.
fn main() {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "trinity-demo".into());
    match gesture_features::presets::preset(&name) {
        Ok(cfg) => println!("{}", cfg.to_json()),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    }
}
