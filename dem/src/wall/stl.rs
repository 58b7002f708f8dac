//! STL reader: binary and ASCII triangle soups.
//!
//! The reader returns the triangles as they are stored, in the file's units (the caller scales
//! them); facet normals in the file are ignored (a [`TriangleMesh`](super::TriangleMesh) computes
//! its own from the vertex order).
//!
//! A binary file has an 80-byte header, a little-endian `u32` triangle count and 50 bytes per
//! triangle (normal, three vertices as `f32`, a `u16` attribute). An ASCII file reads
//! `solid name` … `facet normal nx ny nz` `outer loop` `vertex x y z` ×3 `endloop` `endfacet` …
//! `endsolid name` (keywords in any case; several solids may follow each other). Since some
//! binary files also begin with `solid`, a file whose length matches the binary rule exactly is
//! read as binary; otherwise it is read as ASCII when it begins with `solid` and holds no NUL
//! byte, and is reported as a bad binary file when not.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use glam::DVec3;

/// Bytes of the binary header before the triangle count.
const BINARY_HEADER_BYTES: usize = 80;
/// Bytes of the header plus the `u32` triangle count.
const BINARY_PREAMBLE_BYTES: usize = BINARY_HEADER_BYTES + 4;
/// Bytes of one binary triangle record.
const BINARY_RECORD_BYTES: usize = 50;
/// Name given to the source by [`parse_stl`], which has no file.
const MEMORY_SOURCE: &str = "<memory>";
/// Longest piece of an offending token quoted in an error, characters.
const QUOTED_TOKEN_CHARS: usize = 40;

/// Why an STL file could not be read. Every variant names the file (`<memory>` for
/// [`parse_stl`]).
#[derive(Debug)]
pub enum StlError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// The file is not ASCII (it does not begin with `solid`) and is shorter than a binary
    /// header.
    TooShort {
        /// The file.
        path: PathBuf,
        /// Its length, bytes.
        len_bytes: usize,
    },
    /// A binary file whose length does not match its triangle count (truncated or padded).
    BinaryLength {
        /// The file.
        path: PathBuf,
        /// Triangle count stated in the header.
        triangle_count: u32,
        /// Length that count implies, bytes.
        expected_bytes: u64,
        /// Actual length, bytes.
        actual_bytes: usize,
    },
    /// A binary triangle with a vertex coordinate that is NaN or infinite.
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Index of the triangle (0-based).
        triangle: usize,
    },
    /// A syntax error in an ASCII file.
    Ascii {
        /// The file.
        path: PathBuf,
        /// Line of the error (1-based).
        line: usize,
        /// What is wrong.
        message: String,
    },
}

impl StlError {
    /// The file the error is about (`<memory>` for [`parse_stl`]).
    pub fn path(&self) -> &Path {
        match self {
            StlError::Io { path, .. }
            | StlError::TooShort { path, .. }
            | StlError::BinaryLength { path, .. }
            | StlError::NonFinite { path, .. }
            | StlError::Ascii { path, .. } => path,
        }
    }
}

impl fmt::Display for StlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StlError::Io { path, source } => {
                write!(f, "{}: cannot read STL file: {source}", path.display())
            }
            StlError::TooShort { path, len_bytes } => write!(
                f,
                "{}: not an STL file: {len_bytes} bytes, shorter than a binary header \
                 ({BINARY_PREAMBLE_BYTES} bytes) and not starting with `solid`",
                path.display()
            ),
            StlError::BinaryLength {
                path,
                triangle_count,
                expected_bytes,
                actual_bytes,
            } => write!(
                f,
                "{}: binary STL truncated or corrupt: header says {triangle_count} triangles \
                 ({expected_bytes} bytes) but the file has {actual_bytes} bytes",
                path.display()
            ),
            StlError::NonFinite { path, triangle } => write!(
                f,
                "{}: binary STL triangle {triangle} has a non-finite vertex coordinate",
                path.display()
            ),
            StlError::Ascii {
                path,
                line,
                message,
            } => write!(f, "{}: line {line}: {message}", path.display()),
        }
    }
}

impl std::error::Error for StlError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            StlError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Reads the STL file at `path` (binary or ASCII) and returns its triangles, vertices in the
/// file's units.
pub fn read_stl(path: &Path) -> Result<Vec<[DVec3; 3]>, StlError> {
    let bytes = std::fs::read(path).map_err(|source| StlError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_named(&bytes, path)
}

/// Parses the contents of an STL file (binary or ASCII) and returns its triangles, vertices in
/// the file's units. Errors name the source `<memory>`.
pub fn parse_stl(bytes: &[u8]) -> Result<Vec<[DVec3; 3]>, StlError> {
    parse_named(bytes, Path::new(MEMORY_SOURCE))
}

/// Parses `bytes`, naming `path` in errors.
fn parse_named(bytes: &[u8], path: &Path) -> Result<Vec<[DVec3; 3]>, StlError> {
    let binary_count = binary_triangle_count(bytes);
    if let Some(count) = binary_count {
        let expected = BINARY_PREAMBLE_BYTES as u64 + BINARY_RECORD_BYTES as u64 * u64::from(count);
        if expected == bytes.len() as u64 {
            return parse_binary(bytes, count as usize, path);
        }
    }
    if looks_like_ascii(bytes) {
        return parse_ascii(bytes, path);
    }
    match binary_count {
        None => Err(StlError::TooShort {
            path: path.to_path_buf(),
            len_bytes: bytes.len(),
        }),
        Some(count) => Err(StlError::BinaryLength {
            path: path.to_path_buf(),
            triangle_count: count,
            expected_bytes: BINARY_PREAMBLE_BYTES as u64
                + BINARY_RECORD_BYTES as u64 * u64::from(count),
            actual_bytes: bytes.len(),
        }),
    }
}

/// The triangle count of a binary header, if `bytes` is long enough to hold one.
fn binary_triangle_count(bytes: &[u8]) -> Option<u32> {
    let field = bytes.get(BINARY_HEADER_BYTES..BINARY_PREAMBLE_BYTES)?;
    Some(u32::from_le_bytes([field[0], field[1], field[2], field[3]]))
}

/// True when `bytes` begins (after white space) with `solid` and holds no NUL byte.
fn looks_like_ascii(bytes: &[u8]) -> bool {
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    let rest = &bytes[start..];
    rest.len() >= 5 && rest[..5].eq_ignore_ascii_case(b"solid") && !bytes.contains(&0)
}

/// Reads the `count` records of a binary file whose length has been checked.
fn parse_binary(bytes: &[u8], count: usize, path: &Path) -> Result<Vec<[DVec3; 3]>, StlError> {
    let read_f32 = |at: usize| {
        f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as f64
    };
    let mut triangles = Vec::with_capacity(count);
    for triangle in 0..count {
        // Skip the 12-byte normal; the vertices follow, 12 bytes each.
        let record = BINARY_PREAMBLE_BYTES + triangle * BINARY_RECORD_BYTES + 12;
        let vertex = |k: usize| {
            let at = record + 12 * k;
            DVec3::new(read_f32(at), read_f32(at + 4), read_f32(at + 8))
        };
        let tri = [vertex(0), vertex(1), vertex(2)];
        if !tri.iter().all(|v| v.is_finite()) {
            return Err(StlError::NonFinite {
                path: path.to_path_buf(),
                triangle,
            });
        }
        triangles.push(tri);
    }
    Ok(triangles)
}

/// Splits ASCII text into white-space separated words, tracking 1-based line numbers.
struct Lexer<'a> {
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    words: std::str::SplitWhitespace<'a>,
    line: usize,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            lines: text.lines().enumerate(),
            words: "".split_whitespace(),
            line: 1,
        }
    }

    /// The next word and its line.
    fn next_word(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if let Some(word) = self.words.next() {
                return Some((self.line, word));
            }
            let (index, line) = self.lines.next()?;
            self.line = index + 1;
            self.words = line.split_whitespace();
        }
    }

    /// Drops the rest of the current line (a solid's name).
    fn skip_rest_of_line(&mut self) {
        self.words = "".split_whitespace();
    }
}

/// Parser state for one ASCII file.
struct AsciiParser<'a, 'p> {
    lexer: Lexer<'a>,
    path: &'p Path,
}

impl<'a> AsciiParser<'a, '_> {
    fn error(&self, line: usize, message: String) -> StlError {
        StlError::Ascii {
            path: self.path.to_path_buf(),
            line,
            message,
        }
    }

    /// The next word, or an error naming what was `expected` at the end of the file.
    fn word(&mut self, expected: &str) -> Result<(usize, &'a str), StlError> {
        match self.lexer.next_word() {
            Some(w) => Ok(w),
            None => Err(self.error(
                self.lexer.line,
                format!("unexpected end of file, expected {expected}"),
            )),
        }
    }

    /// Consumes the keyword `keyword` (any case).
    fn keyword(&mut self, keyword: &str) -> Result<(), StlError> {
        let expected = format!("`{keyword}`");
        let (line, word) = self.word(&expected)?;
        if word.eq_ignore_ascii_case(keyword) {
            Ok(())
        } else {
            Err(self.error(
                line,
                format!("expected {expected}, found `{}`", quote(word)),
            ))
        }
    }

    /// Consumes a number; `finite` rejects NaN and infinities.
    fn number(&mut self, finite: bool) -> Result<f64, StlError> {
        let (line, word) = self.word("a number")?;
        match word.parse::<f64>() {
            Ok(x) if x.is_finite() || !finite => Ok(x),
            Ok(_) => Err(self.error(
                line,
                format!("vertex coordinate `{}` is not finite", quote(word)),
            )),
            Err(_) => Err(self.error(line, format!("expected a number, found `{}`", quote(word)))),
        }
    }

    /// Parses the whole file.
    fn parse(mut self) -> Result<Vec<[DVec3; 3]>, StlError> {
        let mut triangles = Vec::new();
        while let Some((line, word)) = self.lexer.next_word() {
            if !word.eq_ignore_ascii_case("solid") {
                return Err(self.error(line, format!("expected `solid`, found `{}`", quote(word))));
            }
            self.lexer.skip_rest_of_line();
            self.solid_body(&mut triangles)?;
        }
        Ok(triangles)
    }

    /// Parses the facets of one solid, through its `endsolid`.
    fn solid_body(&mut self, triangles: &mut Vec<[DVec3; 3]>) -> Result<(), StlError> {
        loop {
            let (line, word) = self.word("`facet` or `endsolid`")?;
            if word.eq_ignore_ascii_case("endsolid") {
                self.lexer.skip_rest_of_line();
                return Ok(());
            }
            if !word.eq_ignore_ascii_case("facet") {
                return Err(self.error(
                    line,
                    format!("expected `facet` or `endsolid`, found `{}`", quote(word)),
                ));
            }
            self.keyword("normal")?;
            for _ in 0..3 {
                self.number(false)?;
            }
            self.keyword("outer")?;
            self.keyword("loop")?;
            let mut tri = [DVec3::ZERO; 3];
            for vertex in &mut tri {
                self.keyword("vertex")?;
                *vertex = DVec3::new(self.number(true)?, self.number(true)?, self.number(true)?);
            }
            self.keyword("endloop")?;
            self.keyword("endfacet")?;
            triangles.push(tri);
        }
    }
}

/// At most [`QUOTED_TOKEN_CHARS`] characters of `word`, for an error message.
fn quote(word: &str) -> String {
    let mut quoted: String = word.chars().take(QUOTED_TOKEN_CHARS).collect();
    if word.chars().nth(QUOTED_TOKEN_CHARS).is_some() {
        quoted.push('…');
    }
    quoted
}

/// Parses an ASCII file.
fn parse_ascii(bytes: &[u8], path: &Path) -> Result<Vec<[DVec3; 3]>, StlError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let valid = &bytes[..e.valid_up_to()];
        StlError::Ascii {
            path: path.to_path_buf(),
            line: 1 + valid.iter().filter(|&&b| b == b'\n').count(),
            message: "invalid UTF-8 in an ASCII STL file".to_owned(),
        }
    })?;
    AsciiParser {
        lexer: Lexer::new(text),
        path,
    }
    .parse()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh, unique file path under the system temp dir.
    fn temp_path(name: &str) -> PathBuf {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let unique = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        std::env::temp_dir().join(format!(
            "hpgr-dem-stl-{}-{nanos}-{unique}-{name}",
            std::process::id()
        ))
    }

    /// Writes `bytes` to a unique temp file, reads it back, removes it.
    fn round_trip(name: &str, bytes: &[u8]) -> (PathBuf, Result<Vec<[DVec3; 3]>, StlError>) {
        let path = temp_path(name);
        std::fs::write(&path, bytes).expect("write temp STL");
        let result = read_stl(&path);
        std::fs::remove_file(&path).expect("remove temp STL");
        (path, result)
    }

    fn sample_triangles() -> Vec<[DVec3; 3]> {
        vec![
            [
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(1.5, 0.0, 0.0),
                DVec3::new(0.0, 2.25, 0.0),
            ],
            [
                DVec3::new(-0.5, 0.125, 3.0),
                DVec3::new(1.0, -7.75, 0.5),
                DVec3::new(0.0625, 4.0, -2.0),
            ],
        ]
    }

    fn binary_bytes(header: &[u8], triangles: &[[DVec3; 3]]) -> Vec<u8> {
        let mut bytes = vec![b' '; BINARY_HEADER_BYTES];
        bytes[..header.len()].copy_from_slice(header);
        bytes.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
        for tri in triangles {
            for x in [0.0f32, 0.0, 1.0] {
                bytes.extend_from_slice(&x.to_le_bytes());
            }
            for v in tri {
                for x in v.to_array() {
                    bytes.extend_from_slice(&(x as f32).to_le_bytes());
                }
            }
            bytes.extend_from_slice(&0u16.to_le_bytes());
        }
        bytes
    }

    fn ascii_text(triangles: &[[DVec3; 3]]) -> String {
        let mut text = String::from("solid test part\n");
        for tri in triangles {
            text.push_str("  facet normal 0 0 1\n    outer loop\n");
            for v in tri {
                text.push_str(&format!("      vertex {:e} {:e} {:e}\n", v.x, v.y, v.z));
            }
            text.push_str("    endloop\n  endfacet\n");
        }
        text.push_str("endsolid test part\n");
        text
    }

    #[test]
    fn binary_round_trip() {
        let tris = sample_triangles();
        let bytes = binary_bytes(b"binary test", &tris);
        let (_, result) = round_trip("binary.stl", &bytes);
        // Every coordinate is exactly representable in f32.
        assert_eq!(result.expect("binary STL"), tris);
    }

    #[test]
    fn binary_starting_with_solid_is_binary() {
        let tris = sample_triangles();
        let bytes = binary_bytes(b"solid but really binary", &tris);
        assert_eq!(parse_stl(&bytes).expect("binary STL"), tris);
    }

    #[test]
    fn empty_binary_is_empty() {
        let bytes = binary_bytes(b"", &[]);
        assert_eq!(parse_stl(&bytes).expect("empty binary").len(), 0);
    }

    #[test]
    fn ascii_round_trip() {
        let tris = sample_triangles();
        let (_, result) = round_trip("ascii.stl", ascii_text(&tris).as_bytes());
        assert_eq!(result.expect("ASCII STL"), tris);
    }

    #[test]
    fn ascii_keywords_any_case_and_several_solids() {
        let text = "SOLID a\nFACET NORMAL 0 0 1 OUTER LOOP\nVERTEX 0 0 0\nVERTEX 1 0 0\n\
                    VERTEX 0 1 0\nENDLOOP ENDFACET\nENDSOLID a\nsolid b\nendsolid\n";
        let tris = parse_stl(text.as_bytes()).expect("ASCII STL");
        assert_eq!(tris, vec![[DVec3::ZERO, DVec3::X, DVec3::Y]]);
    }

    #[test]
    fn truncated_binary_is_an_error() {
        let tris = sample_triangles();
        for header in [&b"plain header"[..], &b"solid header"[..]] {
            let bytes = binary_bytes(header, &tris);
            let truncated = &bytes[..bytes.len() - 7];
            let (path, result) = round_trip("truncated.stl", truncated);
            let err = result.expect_err("truncated binary must fail");
            match &err {
                StlError::BinaryLength {
                    triangle_count,
                    expected_bytes,
                    actual_bytes,
                    ..
                } => {
                    assert_eq!(*triangle_count, 2);
                    assert_eq!(*expected_bytes, 184);
                    assert_eq!(*actual_bytes, 177);
                }
                other => panic!("wrong error {other:?}"),
            }
            assert_eq!(err.path(), path.as_path());
            let message = err.to_string();
            assert!(message.contains(&path.display().to_string()), "{message}");
            assert!(message.contains("177"), "{message}");
        }
    }

    #[test]
    fn short_file_is_an_error() {
        let err = parse_stl(b"abc").expect_err("too short");
        assert!(matches!(err, StlError::TooShort { len_bytes: 3, .. }));
        assert!(err.to_string().contains("<memory>"));
    }

    #[test]
    fn binary_non_finite_is_an_error() {
        let mut tris = sample_triangles();
        tris[1][2].y = f64::NAN;
        let err = parse_stl(&binary_bytes(b"", &tris)).expect_err("NaN vertex");
        assert!(matches!(err, StlError::NonFinite { triangle: 1, .. }));
    }

    #[test]
    fn bad_ascii_token_names_the_line() {
        let text = ascii_text(&sample_triangles()).replacen("vertex 0e0", "vertex abc", 1);
        // Line 1 solid, 2 facet, 3 outer loop, 4 the first vertex.
        let (path, result) = round_trip("bad.stl", text.as_bytes());
        let err = result.expect_err("bad token");
        match &err {
            StlError::Ascii { line, message, .. } => {
                assert_eq!(*line, 4);
                assert!(message.contains("abc"), "{message}");
            }
            other => panic!("wrong error {other:?}"),
        }
        let message = err.to_string();
        assert!(message.contains("line 4"), "{message}");
        assert!(message.contains(&path.display().to_string()), "{message}");
    }

    #[test]
    fn ascii_structure_errors_name_the_line() {
        let text = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n\
                    vertex 0 1 0\nvertex 1 1 0\nendloop\nendfacet\nendsolid\n";
        let err = parse_stl(text.as_bytes()).expect_err("four vertices");
        assert!(matches!(err, StlError::Ascii { line: 7, .. }), "{err}");

        let truncated = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n";
        let err = parse_stl(truncated.as_bytes()).expect_err("truncated ASCII");
        assert!(matches!(err, StlError::Ascii { line: 4, .. }), "{err}");
        assert!(err.to_string().contains("end of file"), "{err}");

        let nan = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 nan 0\n";
        let err = parse_stl(nan.as_bytes()).expect_err("NaN vertex");
        assert!(matches!(err, StlError::Ascii { line: 4, .. }), "{err}");
    }

    #[test]
    fn missing_file_is_an_io_error() {
        let path = temp_path("missing.stl");
        let err = read_stl(&path).expect_err("missing file");
        assert!(matches!(err, StlError::Io { .. }));
        assert!(err.to_string().contains(&path.display().to_string()));
        assert!(std::error::Error::source(&err).is_some());
    }
}
