//! Serve the viewer without the CLI: `cargo run -p protograsp-web --example serve -- [--port N]
//! [--root DIR]` (defaults: a free port, `www/`). Same code as `protograsp serve`
//! (cli/src/serve.rs, included by path).

#[path = "../../cli/src/serve.rs"]
mod serve;

use std::path::PathBuf;

fn main() {
    let mut port = 0u16;
    let mut root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../www");
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match (a.as_str(), args.next()) {
            ("--port", Some(v)) => {
                port = v
                    .parse()
                    .unwrap_or_else(|_| fail(&format!("--port {v}: not a port")))
            }
            ("--root", Some(v)) => root = PathBuf::from(v),
            _ => fail("usage: serve [--port N] [--root DIR]"),
        }
    }
    if let Err(e) = serve::run(port, &root) {
        fail(&e.to_string());
    }
}

fn fail(msg: &str) -> ! {
    eprintln!("serve: {msg}");
    std::process::exit(2)
}
