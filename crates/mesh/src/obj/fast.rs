//! The common OBJ lines (`v`, `vt`, `vn`, `f` with plain decimal numbers and indices)
//! read straight from the bytes of the file, one pass over each line.
//!
//! This is a filter in front of the general parser, not a second parser: a line it
//! reads gives exactly the numbers and indices the general path reads from it, and
//! anything else (a comment, an exponent, a long number, non-ASCII text, a line
//! without its line feed) is refused, to be read by the general path, which says what
//! is wrong where something is.

/// What a common line holds, before it is stored.
#[allow(
    clippy::large_enum_variant,
    reason = "made and stored within one line's parse, never kept or moved in bulk"
)]
pub(super) enum Line {
    /// `v` with its numbers (at most 7) and how many there were.
    Vertex([f64; 7], usize),
    /// `vt` with its numbers (at most 3) and how many there were.
    TexCoord([f64; 3], usize),
    /// `vn` with exactly three numbers.
    Normal([f64; 3]),
    /// `f` with its corners' 1-based `[v, vt, vn]` (0 where absent, never 0 for `v`;
    /// at most 16 corners) and how many there were.
    Face([[i64; 3]; 16], usize),
}

/// Spaces within a line: the ASCII whitespace `str::split_whitespace` splits at, but
/// the line feed, which ends the line.
#[inline]
fn is_blank(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | 0x0b | 0x0c | b'\r')
}

/// Whether a word ends at `i`: a space, the line feed, or the end of the text.
#[inline]
fn word_ends(s: &[u8], i: usize) -> bool {
    s.get(i).is_none_or(|&b| is_blank(b) || b == b'\n')
}

#[inline]
fn skip_blanks(s: &[u8], mut i: usize) -> usize {
    while s.get(i).is_some_and(|&b| is_blank(b)) {
        i += 1;
    }
    i
}

/// The powers of ten that `f64` holds exactly.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// A number `[+-]digits[.digits]` starting at `s[i]` (at least one digit, at most 19,
/// no exponent), and where it ends; `None` for any other form. Its digits make an
/// integer `m ≤ 2^53` and it has at most 22 after the point, so `m` and `10^frac` are
/// exact doubles and their quotient is the correctly rounded value: the same bits as
/// `str::parse::<f64>` (Clinger's fast path).
#[inline]
pub(super) fn number(s: &[u8], mut i: usize) -> Option<(f64, usize)> {
    let negative = s.get(i) == Some(&b'-');
    if negative || s.get(i) == Some(&b'+') {
        i += 1;
    }
    let (mut m, mut digits, mut frac) = (0u64, 0u32, 0usize);
    let mut point = false;
    loop {
        match s.get(i) {
            Some(&b) if b.is_ascii_digit() => {
                if digits == 19 {
                    return None;
                }
                m = m * 10 + u64::from(b - b'0');
                digits += 1;
                frac += usize::from(point);
            }
            Some(b'.') if !point => point = true,
            _ => break,
        }
        i += 1;
    }
    if digits == 0 || m > 1 << 53 || frac >= POW10.len() {
        return None;
    }
    let x = m as f64 / POW10[frac];
    Some((if negative { -x } else { x }, i))
}

/// An index `[+-]digits` (1 to 18 digits, not zero) starting at `s[i]`, and where it
/// ends: what `parse_index` reads from such a word.
#[inline]
fn index(s: &[u8], mut i: usize) -> Option<(i64, usize)> {
    let negative = s.get(i) == Some(&b'-');
    if negative || s.get(i) == Some(&b'+') {
        i += 1;
    }
    let start = i;
    let mut value = 0i64;
    while let Some(&b) = s.get(i)
        && b.is_ascii_digit()
    {
        if i - start == 18 {
            return None;
        }
        value = value * 10 + i64::from(b - b'0');
        i += 1;
    }
    if i == start || value == 0 {
        return None;
    }
    Some((if negative { -value } else { value }, i))
}

/// A face corner `v`, `v/vt`, `v//vn`, `v/vt/vn` (or with an empty last part, as
/// `v/` and `v/vt/`) starting at `s[i]`, 0 for the absent indices, and where it ends:
/// what `fast_corner` reads from such a word.
#[inline]
fn corner(s: &[u8], i: usize) -> Option<([i64; 3], usize)> {
    let mut out = [0i64; 3];
    let (v, mut i) = index(s, i)?;
    out[0] = v;
    for slot in &mut out[1..] {
        if s.get(i) != Some(&b'/') {
            break;
        }
        i += 1;
        if !(word_ends(s, i) || s.get(i) == Some(&b'/')) {
            (*slot, i) = index(s, i)?;
        }
    }
    word_ends(s, i).then_some((out, i))
}

/// At most `N` numbers from `s[i]` to the line feed, and how many; `None` for more, for
/// anything but numbers, or for the end of the text before a line feed. With the
/// number of bytes through the line feed.
#[inline]
fn numbers<const N: usize>(s: &[u8], mut i: usize) -> Option<([f64; N], usize, usize)> {
    let mut v = [0f64; N];
    let mut len = 0;
    loop {
        i = skip_blanks(s, i);
        if *s.get(i)? == b'\n' {
            return Some((v, len, i + 1));
        }
        let (x, end) = number(s, i)?;
        if !word_ends(s, end) {
            return None;
        }
        *v.get_mut(len)? = x;
        len += 1;
        i = end;
    }
}

/// The corners from `s[i]` to the line feed, as [`numbers`] reads numbers.
#[inline]
fn corners(s: &[u8], mut i: usize) -> Option<([[i64; 3]; 16], usize, usize)> {
    let mut v = [[0i64; 3]; 16];
    let mut len = 0;
    loop {
        i = skip_blanks(s, i);
        if *s.get(i)? == b'\n' {
            return Some((v, len, i + 1));
        }
        let (c, end) = corner(s, i)?;
        *v.get_mut(len)? = c;
        len += 1;
        i = end;
    }
}

/// The common line at the start of `s` and the number of bytes through its line feed;
/// `None` when the line is anything else (then nothing about it is known).
#[inline]
pub(super) fn read_line(s: &[u8]) -> Option<(Line, usize)> {
    let i = skip_blanks(s, 0);
    let blank_at = |k: usize| s.get(k).is_some_and(|&b| is_blank(b));
    match (s.get(i), s.get(i + 1)) {
        (Some(b'v'), _) if blank_at(i + 1) => {
            numbers::<7>(s, i + 1).map(|(v, len, used)| (Line::Vertex(v, len), used))
        }
        (Some(b'v'), Some(b't')) if blank_at(i + 2) => {
            numbers::<3>(s, i + 2).map(|(v, len, used)| (Line::TexCoord(v, len), used))
        }
        (Some(b'v'), Some(b'n')) if blank_at(i + 2) => match numbers::<3>(s, i + 2)? {
            (v, 3, used) => Some((Line::Normal(v), used)),
            _ => None,
        },
        (Some(b'f'), _) if blank_at(i + 1) => {
            corners(s, i + 1).map(|(c, len, used)| (Line::Face(c, len), used))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every word the fast path reads as a number is the number `str::parse` reads, bit
    /// for bit; and the plain decimals, the form exporters write, are all read.
    #[test]
    fn numbers_are_those_str_parse_reads() {
        let tricky = [
            "0",
            "-0",
            "+0",
            "0.0",
            "-0.0",
            "5.",
            "-5.",
            ".5",
            "-.5",
            "+.5",
            "+5",
            ".",
            "-.",
            "+",
            "-",
            "",
            "1.5.2",
            "00012.5000",
            "9007199254740992",
            "9007199254740993",
            "0.1",
            "0.2",
            "0.3",
            "-13.750000",
            "1234567890123456789",
            "12345678901234567890",
            "0.0000000000000000000001",
            "0.00000000000000000000001",
            "1e5",
            "1x",
            "3.4028235e38",
            "123456789.123456789",
        ];
        let mut words: Vec<String> = tricky.iter().map(|w| w.to_string()).collect();
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..200_000 {
            let digits = 1 + next() % 19;
            let point = next() % (digits + 2);
            let mut w = String::new();
            match next() % 4 {
                0 => w.push('-'),
                1 => w.push('+'),
                _ => {}
            }
            for d in 0..digits {
                if d == point {
                    w.push('.');
                }
                w.push(char::from(b'0' + (next() % 10) as u8));
            }
            words.push(w);
            let v = (next() % 4_000_000_001) as f64 / 1e5 - 20_000.0;
            words.push(format!("{v:.6}"));
            words.push(format!("{}", f32::from_bits(next() as u32 & 0x7f7f_ffff)));
        }
        let mut read = 0;
        for w in &words {
            let bytes = w.as_bytes();
            let std = w.parse::<f64>().ok();
            match number(bytes, 0) {
                Some((v, end)) if end == bytes.len() => {
                    let std = std.unwrap_or_else(|| panic!("`{w}`: read, but std refuses it"));
                    assert_eq!(v.to_bits(), std.to_bits(), "`{w}`");
                    read += 1;
                }
                // Refused, or not a whole word: the general path reads it.
                _ => {}
            }
        }
        assert!(read > 400_000, "most words are read: {read}");
        for w in ["-13.750000", "0.998630", "5.", ".5", "+.5", "-0"] {
            assert!(number(w.as_bytes(), 0).is_some(), "`{w}` is read");
        }
        for w in [
            ".",
            "+",
            "-",
            "",
            "12345678901234567890",
            "9007199254740993",
        ] {
            assert!(number(w.as_bytes(), 0).is_none(), "`{w}` is left to std");
        }
    }

    #[test]
    fn corners_are_read_as_the_general_path_reads_them() {
        let cases: [(&str, Option<[i64; 3]>); 16] = [
            ("1", Some([1, 0, 0])),
            ("1/2", Some([1, 2, 0])),
            ("1//3", Some([1, 0, 3])),
            ("1/2/3", Some([1, 2, 3])),
            ("1/", Some([1, 0, 0])),
            ("1//", Some([1, 0, 0])),
            ("1/2/", Some([1, 2, 0])),
            ("-1/+2/-3", Some([-1, 2, -3])),
            ("/1", None),
            ("0", None),
            ("1/0", None),
            ("1/2/3/4", None),
            ("1/x", None),
            ("1/+", None),
            ("-", None),
            ("1234567890123456789", None),
        ];
        for (w, want) in cases {
            assert_eq!(corner(w.as_bytes(), 0).map(|c| c.0), want, "`{w}`");
        }
    }

    #[test]
    fn lines_are_read_whole_or_refused() {
        let face = |s: &str| match read_line(s.as_bytes()) {
            Some((Line::Face(c, len), used)) => Some((c[..len].to_vec(), used)),
            _ => None,
        };
        assert_eq!(
            face(" f 1//1\t2//2 3//3 \r\nv 1 2 3\n"),
            Some((vec![[1, 0, 1], [2, 0, 2], [3, 0, 3]], 20))
        );
        match read_line(b"v -1.5 2 +3. 1\nf") {
            Some((Line::Vertex(v, 4), 15)) => assert_eq!(v[..4], [-1.5, 2.0, 3.0, 1.0]),
            _ => panic!("a vertex with w"),
        }
        match read_line(b"vt 0.25\n") {
            Some((Line::TexCoord(v, 1), 8)) => assert_eq!(v[0], 0.25),
            _ => panic!("a texture coordinate"),
        }
        let refused = [
            "v 1 2 3",             // no line feed: the general path decides
            "v 1 2 3 # c\n",       // a comment
            "v 1e3 2 3\n",         // an exponent
            "v 1 2 3 4 5 6 7 8\n", // too many numbers
            "vn 1 2\n",            // too few for a normal
            "v\n",                 // nothing
            "vx 1 2 3\n",          // another keyword
            "f 1 2 3é\n",          // non-ASCII
            "f 1 2 0\n",           // a zero index
            "v 1,5 2 3\n",
        ];
        for line in refused {
            assert!(read_line(line.as_bytes()).is_none(), "{line:?}");
        }
        let many: String = "f".to_string() + &" 1".repeat(17) + "\n";
        assert!(read_line(many.as_bytes()).is_none(), "17 corners");
    }
}
