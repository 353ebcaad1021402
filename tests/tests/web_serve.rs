//! `protograsp serve` (cli/src/serve.rs, included here by path so this crate needs no
//! dependency on the CLI): MIME types, cross-origin isolation headers, path traversal.

#[allow(dead_code)]
#[path = "../../cli/src/serve.rs"]
mod serve;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("protograsp-serve-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("www/pkg")).unwrap();
    std::fs::write(
        dir.join("www/index.html"),
        "<!doctype html><title>t</title>",
    )
    .unwrap();
    std::fs::write(dir.join("www/pkg/m_bg.wasm"), b"\0asm\x01\0\0\0").unwrap();
    std::fs::write(dir.join("www/pkg/m.js"), "export {}").unwrap();
    std::fs::write(dir.join("www/a b.json"), "{}").unwrap();
    std::fs::write(dir.join("secret.txt"), "secret").unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(dir.join("secret.txt"), dir.join("www/link.txt")).unwrap();
    dir
}

fn get(addr: &str, raw: &str) -> (u16, String, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.write_all(raw.as_bytes()).unwrap();
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).unwrap();
    let split = buf
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .map_or(buf.len(), |i| i + 4);
    let head = String::from_utf8_lossy(&buf[..split]).to_string();
    let code = head
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    (code, head, buf[split..].to_vec())
}

#[test]
fn serves_the_page_with_types_and_isolation_headers() {
    let dir = root();
    let (listener, www) = serve::bind(0, &dir.join("www")).unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    std::thread::spawn(move || serve::serve(listener, &www));
    let g = |path: &str| get(&addr, &format!("GET {path} HTTP/1.1\r\nHost: x\r\n\r\n"));

    let (c, h, b) = g("/");
    assert_eq!(c, 200);
    assert!(h.contains("Content-Type: text/html"), "{h}");
    assert!(
        h.contains("Cross-Origin-Opener-Policy: same-origin")
            && h.contains("Cross-Origin-Embedder-Policy: require-corp")
    );
    assert!(b.starts_with(b"<!doctype html>"));
    let (c, h, b) = g("/pkg/m_bg.wasm?v=1");
    assert_eq!(c, 200);
    assert!(h.contains("Content-Type: application/wasm"), "{h}");
    assert!(h.contains("Content-Length: 8"));
    assert_eq!(b, b"\0asm\x01\0\0\0");
    assert!(g("/pkg/m.js").1.contains("text/javascript"));
    assert_eq!(g("/a%20b.json").0, 200);
    assert_eq!(g("/missing.js").0, 404);
    for bad in [
        "/../secret.txt",
        "/%2e%2e/secret.txt",
        "/pkg/..%2f..%2fsecret.txt",
        "/pkg/%2E%2E/%2E%2E/secret.txt",
        "/a\\..\\secret.txt",
        "/%00",
        "/link.txt",
    ] {
        let (c, _, b) = g(bad);
        assert!(c == 403 || c == 400, "{bad}: {c}");
        assert!(!String::from_utf8_lossy(&b).contains("secret"), "{bad}");
    }
    assert_eq!(g("http://example.com/secret.txt").0, 400);
    assert_eq!(g("/%zz").0, 400);
    let (c, _, b) = get(&addr, "HEAD /index.html HTTP/1.1\r\n\r\n");
    assert_eq!(c, 200);
    assert!(b.is_empty());
    assert_eq!(
        get(
            &addr,
            "POST /index.html HTTP/1.1\r\nContent-Length: 0\r\n\r\n"
        )
        .0,
        405
    );
    assert_eq!(get(&addr, "garbage\r\n\r\n").0, 400);
    let huge = format!("GET / HTTP/1.1\r\nX: {}\r\n\r\n", "a".repeat(20_000));
    assert_eq!(get(&addr, &huge).0, 431);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mime_types_and_resolution() {
    assert_eq!(serve::mime(Path::new("a/b.WASM")), "application/wasm");
    assert_eq!(serve::mime(Path::new("x.pcd")), "text/plain; charset=utf-8");
    assert_eq!(serve::mime(Path::new("x.ply")), "application/octet-stream");
    assert!(serve::bind(0, Path::new("/definitely/not/here")).is_err());
}
