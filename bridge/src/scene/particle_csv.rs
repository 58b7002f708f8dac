//! Particle CSV files: the input layout of `[[particle_files]]` and the `--final-particles`
//! output.
//!
//! Input: a header line naming the columns, then one particle per line, comma separated (blank
//! lines are skipped). Columns, in any order:
//!
//! | column | unit | |
//! |---|---|---|
//! | `x_m`, `y_m`, `z_m` | m | required |
//! | `radius_m` or `diameter_m` | m | exactly one required |
//! | `id` | – | optional, ignored (particles are numbered in file order) |
//! | `density_kg_m3` or `density_kg_per_m3` | kg/m³ | optional; must equal the material's density |
//! | `vx_m_per_s`, `vy_m_per_s`, `vz_m_per_s` | m/s | optional, all three or none |
//! | `wx_rad_per_s`, `wy_rad_per_s`, `wz_rad_per_s` | rad/s | optional, all three or none |
//!
//! Any other column is an error that names it. So the dense-bed file
//! (`id,diameter_m,density_kg_m3,x_m,y_m,z_m`) and the final-particles output of a run
//! ([`FINAL_PARTICLES_HEADER`]) can both be read. A file whose name ends in `.gz` is
//! decompressed first.

use std::fmt::Write as _;
use std::io::Read;
use std::path::Path;

use glam::DVec3;
use hpgr_dem::ParticleSet;

/// The header of the final-particles CSV, exactly.
pub const FINAL_PARTICLES_HEADER: &str = "id,radius_m,x_m,y_m,z_m,vx_m_per_s,vy_m_per_s,\
vz_m_per_s,wx_rad_per_s,wy_rad_per_s,wz_rad_per_s";

/// One particle of a CSV file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CsvParticle {
    /// Radius, m.
    pub radius_m: f64,
    /// Centre, m.
    pub position_m: DVec3,
    /// Velocity, m/s (zero when the file has none).
    pub velocity_m_s: DVec3,
    /// Angular velocity, rad/s (zero when the file has none).
    pub spin_rad_s: DVec3,
    /// Density given by the file, kg/m³.
    pub density_kg_m3: Option<f64>,
    /// Line of the file (1-based), for errors.
    pub line: usize,
}

/// A CSV problem: the line (1-based; 0 for the file as a whole) and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct CsvProblem {
    /// Line, 1-based (0: not about one line).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl CsvProblem {
    fn at(line: usize, message: impl Into<String>) -> Self {
        Self {
            line,
            message: message.into(),
        }
    }
}

/// Reads the file's text (decompressing `.gz`); the error is the I/O error's text.
pub fn read_text(path: &Path) -> std::io::Result<String> {
    let bytes = std::fs::read(path)?;
    if path.extension().is_some_and(|e| e == "gz") {
        let mut text = String::new();
        flate2::read::GzDecoder::new(bytes.as_slice()).read_to_string(&mut text)?;
        Ok(text)
    } else {
        String::from_utf8(bytes)
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
    }
}

/// Longest text of a field that an error quotes whole, characters.
const SHOWN_CHARS: usize = 40;

/// `field` as an error quotes it: whole when short, else its start and `…`.
fn shown(field: &str) -> String {
    match field.char_indices().nth(SHOWN_CHARS) {
        Some((at, _)) => format!("{}…", &field[..at]),
        None => field.to_string(),
    }
}

/// Column indices of one layout.
struct Layout {
    position: [usize; 3],
    size: (usize, bool),
    density: Option<usize>,
    velocity: Option<[usize; 3]>,
    spin: Option<[usize; 3]>,
    columns: usize,
}

fn layout(header: &str) -> Result<Layout, CsvProblem> {
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    const KNOWN: [&str; 14] = [
        "id",
        "x_m",
        "y_m",
        "z_m",
        "radius_m",
        "diameter_m",
        "density_kg_m3",
        "density_kg_per_m3",
        "vx_m_per_s",
        "vy_m_per_s",
        "vz_m_per_s",
        "wx_rad_per_s",
        "wy_rad_per_s",
        "wz_rad_per_s",
    ];
    // A scene may name any file (`/etc/passwd`): one whose first line names none of the columns
    // is not a particle file, and its text is not quoted.
    if !names.iter().any(|n| KNOWN.contains(n)) {
        return Err(CsvProblem::at(
            1,
            "column 1: expected the header of a particle CSV file, a line naming its columns \
             such as `id,radius_m,x_m,y_m,z_m`; this line names none of them (its text is not \
             shown), so the file is not a particle file",
        ));
    }
    let unknown: Vec<String> = names
        .iter()
        .enumerate()
        .filter(|(_, n)| n.is_empty() || !KNOWN.contains(n))
        .map(|(k, n)| format!("`{}` (column {})", shown(n), k + 1))
        .collect();
    if !unknown.is_empty() {
        return Err(CsvProblem::at(
            1,
            format!(
                "unknown column(s) {} (known: id, x_m, y_m, z_m, radius_m or diameter_m, \
                 density_kg_m3, vx_m_per_s…, wx_rad_per_s…)",
                unknown.join(", ")
            ),
        ));
    }
    for (k, n) in names.iter().enumerate() {
        if names[..k].contains(n) {
            return Err(CsvProblem::at(1, format!("column `{n}` appears twice")));
        }
    }
    let find = |n: &str| names.iter().position(|c| *c == n);
    let need = |n: &str| find(n).ok_or_else(|| CsvProblem::at(1, format!("no column `{n}`")));
    let position = [need("x_m")?, need("y_m")?, need("z_m")?];
    let size = match (find("radius_m"), find("diameter_m")) {
        (Some(r), None) => (r, false),
        (None, Some(d)) => (d, true),
        (Some(_), Some(_)) => {
            return Err(CsvProblem::at(
                1,
                "both `radius_m` and `diameter_m` columns: give one",
            ))
        }
        (None, None) => {
            return Err(CsvProblem::at(1, "no `radius_m` or `diameter_m` column"));
        }
    };
    let density = match (find("density_kg_m3"), find("density_kg_per_m3")) {
        (Some(_), Some(_)) => {
            return Err(CsvProblem::at(
                1,
                "both `density_kg_m3` and `density_kg_per_m3` columns: give one",
            ))
        }
        (a, b) => a.or(b),
    };
    let triple = |names3: [&str; 3]| -> Result<Option<[usize; 3]>, CsvProblem> {
        let found = names3.map(find);
        match found {
            [Some(a), Some(b), Some(c)] => Ok(Some([a, b, c])),
            [None, None, None] => Ok(None),
            _ => Err(CsvProblem::at(
                1,
                format!(
                    "columns {}: give all three or none",
                    names3.map(|n| format!("`{n}`")).join(", ")
                ),
            )),
        }
    };
    Ok(Layout {
        position,
        size,
        density,
        velocity: triple(["vx_m_per_s", "vy_m_per_s", "vz_m_per_s"])?,
        spin: triple(["wx_rad_per_s", "wy_rad_per_s", "wz_rad_per_s"])?,
        columns: names.len(),
    })
}

/// Parses a particle CSV text (layout in the module documentation).
pub fn parse(text: &str) -> Result<Vec<CsvParticle>, CsvProblem> {
    let mut lines = text.lines().enumerate();
    let header = loop {
        match lines.next() {
            Some((_, l)) if l.trim().is_empty() => continue,
            Some((_, l)) => break l,
            None => return Err(CsvProblem::at(0, "empty file: no header line")),
        }
    };
    let layout = layout(header.trim_start_matches('\u{feff}'))?;
    let mut out = Vec::new();
    for (k, line) in lines {
        let line_no = k + 1;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != layout.columns {
            return Err(CsvProblem::at(
                line_no,
                format!(
                    "{} fields, the header has {} columns",
                    fields.len(),
                    layout.columns
                ),
            ));
        }
        let num = |c: usize| -> Result<f64, CsvProblem> {
            let v: f64 = fields[c].parse().map_err(|_| {
                CsvProblem::at(
                    line_no,
                    format!("column {}: `{}` is not a number", c + 1, shown(fields[c])),
                )
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(CsvProblem::at(
                    line_no,
                    format!("`{}` is not finite", fields[c]),
                ))
            }
        };
        let vec3 = |c: [usize; 3]| -> Result<DVec3, CsvProblem> {
            Ok(DVec3::new(num(c[0])?, num(c[1])?, num(c[2])?))
        };
        let size = num(layout.size.0)?;
        let radius_m = if layout.size.1 { 0.5 * size } else { size };
        if radius_m <= 0.0 {
            return Err(CsvProblem::at(
                line_no,
                format!("particle size must be positive, got {size} m"),
            ));
        }
        out.push(CsvParticle {
            radius_m,
            position_m: vec3(layout.position)?,
            velocity_m_s: layout.velocity.map(vec3).transpose()?.unwrap_or_default(),
            spin_rad_s: layout.spin.map(vec3).transpose()?.unwrap_or_default(),
            density_kg_m3: layout.density.map(num).transpose()?,
            line: line_no,
        });
    }
    Ok(out)
}

/// The final-particles CSV of `particles`: [`FINAL_PARTICLES_HEADER`], then one line per
/// particle in increasing id order, every number in Rust's shortest round-trip `{:e}` form.
pub fn final_particles_csv(particles: &ParticleSet) -> String {
    let mut order: Vec<usize> = (0..particles.len()).collect();
    order.sort_by_key(|&i| particles.id[i]);
    let mut s = String::with_capacity(160 * (particles.len() + 1));
    s.push_str(FINAL_PARTICLES_HEADER);
    s.push('\n');
    for i in order {
        let x = particles.position_m[i];
        let v = particles.velocity_m_s[i];
        let w = particles.spin_rad_s[i];
        // Writing to a String cannot fail.
        let _ = writeln!(
            s,
            "{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            particles.id[i], particles.radius_m[i], x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_dense_bed_layout() {
        let text = "id,diameter_m,density_kg_m3,x_m,y_m,z_m\n0,0.008,3011,0.1,0.2,0.3\n\n\
                    1,0.004,3011,-1e-3,0,5e-2\n";
        let p = parse(text).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p[0].radius_m, 0.004);
        assert_eq!(p[1].position_m, DVec3::new(-1e-3, 0.0, 5e-2));
        assert_eq!(p[1].density_kg_m3, Some(3011.0));
        assert_eq!(p[1].line, 4);
    }

    #[test]
    fn unknown_columns_are_named() {
        let e = parse("x_m,y_m,z_m,radius_m,colour\n").unwrap_err();
        assert!(e.message.contains("`colour`"), "{}", e.message);
        let e = parse("x_m,y_m,z_m,radius_m,vx_m_per_s\n").unwrap_err();
        assert!(e.message.contains("all three"), "{}", e.message);
        let e = parse("x_m,y_m,z_m,radius_m\n1,2,3\n").unwrap_err();
        assert_eq!(e.line, 2);
        let e = parse("x_m,y_m,z_m,radius_m\n1,2,3,abc\n").unwrap_err();
        assert!(e.message.contains("column 4: `abc`"), "{}", e.message);
    }

    /// A file that is not a particle file is refused without its text in the error.
    #[test]
    fn a_file_that_is_not_a_particle_file_is_not_quoted() {
        let e = parse("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1\n").unwrap_err();
        assert_eq!(e.line, 1);
        assert!(
            e.message.contains("column 1") && e.message.contains("not a particle file"),
            "{}",
            e.message
        );
        assert!(!e.message.contains("root"), "{}", e.message);
        let e = parse(&format!("x_m,y_m,z_m,{}\n", "s".repeat(100))).unwrap_err();
        assert!(e.message.contains("…` (column 4)"), "{}", e.message);
    }

    #[test]
    fn final_particles_round_trip() {
        let mut set = ParticleSet::default();
        set.push(
            &hpgr_dem::NewParticle {
                radius_m: 0.1 / 3.0,
                material: 0,
                position_m: DVec3::new(1.0 / 7.0, -2.5e-9, 3.0),
                velocity_m_s: DVec3::new(0.1, 0.2, 0.3),
                spin_rad_s: DVec3::new(-1.0, 0.0, 1e300),
            },
            1000.0,
        );
        let text = final_particles_csv(&set);
        assert!(text.starts_with(&format!("{FINAL_PARTICLES_HEADER}\n")));
        let back = parse(&text).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].radius_m, set.radius_m[0]);
        assert_eq!(back[0].position_m, set.position_m[0]);
        assert_eq!(back[0].velocity_m_s, set.velocity_m_s[0]);
        assert_eq!(back[0].spin_rad_s, set.spin_rad_s[0]);
    }
}
