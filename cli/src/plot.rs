//! The paper's Fig. 4 as SVG: the 2D embedding of each preshape's candidates, clusters
//! coloured, prototypes marked with black dots.

use protograsp::dictionary::Dictionary;
use std::fmt::Write;

const COLOURS: [&str; 8] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

pub fn fig4(dict: &Dictionary) -> String {
    let (w, h, pad) = (420.0, 380.0, 40.0);
    let panels = dict.embeddings.len().max(1);
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif" font-size="12">"#,
        w * panels as f64,
        h
    );
    for (pi, e) in dict.embeddings.iter().enumerate() {
        let x0 = pi as f64 * w;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for c in &e.coords {
            for d in 0..2 {
                lo[d] = lo[d].min(c[d]);
                hi[d] = hi[d].max(c[d]);
            }
        }
        let span = [(hi[0] - lo[0]).max(1e-9), (hi[1] - lo[1]).max(1e-9)];
        let map = |c: &[f64; 2]| {
            (
                x0 + pad + (c[0] - lo[0]) / span[0] * (w - 2.0 * pad),
                h - pad - (c[1] - lo[1]) / span[1] * (h - 2.0 * pad),
            )
        };
        let _ = write!(
            s,
            r#"<rect x="{}" y="10" width="{}" height="{}" fill="none" stroke="grey"/><text x="{}" y="28">{}: {} candidates, {} clusters</text>"#,
            x0 + 10.0,
            w - 20.0,
            h - 20.0,
            x0 + 20.0,
            e.group(),
            e.candidates.len(),
            e.k
        );
        for (i, c) in e.coords.iter().enumerate() {
            let (x, y) = map(c);
            let info = &dict.candidates[e.candidates[i]];
            let _ = write!(
                s,
                r#"<circle cx="{x:.1}" cy="{y:.1}" r="5" fill="{}" fill-opacity="0.8"><title>candidate {}: {} {}</title></circle>"#,
                COLOURS[e.labels[i] % COLOURS.len()],
                e.candidates[i],
                info.demo,
                info.roi
            );
        }
        for p in dict
            .prototypes
            .iter()
            .filter(|p| p.preshape == e.preshape && p.grip == e.grip)
        {
            if let Some(i) = e
                .candidates
                .iter()
                .position(|&c| c == p.provenance.candidate)
            {
                let (x, y) = map(&e.coords[i]);
                let _ = write!(
                    s,
                    r#"<circle cx="{x:.1}" cy="{y:.1}" r="3" fill="black"><title>prototype {}</title></circle>"#,
                    p.id
                );
            }
        }
    }
    s.push_str("</svg>\n");
    s
}
