//! `firmware-sim`: the robot-side controller against a simulated KUKA iiwa 7 and Schunk SDH,
//! serving the protograsp command layer over TCP and serial. See `firmware-sim --help`.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = if args.first().map(String::as_str) == Some("bench") {
        firmware_sim::host::bench::run(&args[1..])
    } else {
        firmware_sim::host::Options::parse(&args).and_then(|o| firmware_sim::host::run(&o))
    };
    if let Err(e) = result {
        eprintln!("firmware-sim: {e}");
        std::process::exit(2);
    }
}
