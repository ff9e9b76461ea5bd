//! Unit tests of the lab formats on files built byte by byte here (what the writers in
//! tests/crosscheck do not make: big-endian MAT-files, interleaved TDMS data, hostile
//! size claims, nesting and compression bombs).

use std::path::Path;

use super::*;

fn p() -> &'static Path {
    Path::new("x.mat")
}

/// A MAT data element: tag, data, padding to 8 bytes.
fn elem(ty: u32, data: &[u8]) -> Vec<u8> {
    let mut v = ty.to_le_bytes().to_vec();
    v.extend((data.len() as u32).to_le_bytes());
    v.extend(data);
    v.resize(v.len().div_ceil(8) * 8, 0);
    v
}

/// A miMATRIX of `class` with `dims`, `name` and the rest of its body.
fn matrix(class: u32, dims: &[i32], name: &str, body: &[u8]) -> Vec<u8> {
    let mut m = elem(6, &[class.to_le_bytes(), 0u32.to_le_bytes()].concat());
    m.extend(elem(
        5,
        &dims
            .iter()
            .flat_map(|d| d.to_le_bytes())
            .collect::<Vec<_>>(),
    ));
    m.extend(elem(1, name.as_bytes()));
    m.extend(body);
    elem(14, &m)
}

fn doubles(v: &[f64]) -> Vec<u8> {
    elem(
        9,
        &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>(),
    )
}

fn header() -> Vec<u8> {
    let mut h = b"MATLAB 5.0 MAT-file, written by the tests".to_vec();
    h.resize(124, b' ');
    h.extend([0, 1, b'I', b'M']);
    h
}

fn mat(vars: &[Vec<u8>]) -> Vec<u8> {
    let mut b = header();
    for v in vars {
        b.extend(v);
    }
    b
}

#[test]
fn mat_plain_vectors_and_a_big_endian_file() {
    let b = mat(&[matrix(6, &[1, 3], "u", &doubles(&[1.0, 2.0, 3.0]))]);
    let vars = mat::parse(p(), &b).unwrap();
    assert_eq!(vars[0].name, "u");
    assert_eq!(vars[0].value.vector(), Some(&[1.0, 2.0, 3.0][..]));
    // The same variable big-endian: every 4-byte word and the doubles swapped.
    let mut be = header();
    be[124..128].copy_from_slice(&[1, 0, b'M', b'I']);
    let word = |x: u32| x.to_be_bytes();
    let mut m: Vec<u8> = Vec::new();
    m.extend(
        word(6)
            .iter()
            .chain(&word(8))
            .chain(&word(6))
            .chain(&word(0)),
    );
    m.extend(
        word(5)
            .iter()
            .chain(&word(8))
            .chain(&word(1))
            .chain(&word(2)),
    );
    m.extend(word(1).iter().chain(&word(1)).chain(b"y\0\0\0\0\0\0\0"));
    m.extend(word(9).iter().chain(&word(16)));
    m.extend(0.5f64.to_be_bytes().iter().chain(&(-2.0f64).to_be_bytes()));
    be.extend(word(14).iter().chain(&word(m.len() as u32)));
    be.extend(m);
    let vars = mat::parse(p(), &be).unwrap();
    assert_eq!(vars[0].name, "y");
    assert_eq!(vars[0].value.vector(), Some(&[0.5, -2.0][..]));
}

#[test]
fn mat_size_claims_are_checked_against_the_data() {
    // 1e9 cells claimed in a few bytes.
    let b = mat(&[matrix(1, &[1, 1_000_000_000], "c", &[])]);
    let e = mat::parse(p(), &b).unwrap_err().to_string();
    assert!(e.contains("variable c") && e.contains("claim"), "{e}");
    // Dimensions that overflow usize when multiplied.
    let b = mat(&[matrix(
        6,
        &[i32::MAX, i32::MAX, i32::MAX],
        "u",
        &doubles(&[1.0]),
    )]);
    let e = mat::parse(p(), &b).unwrap_err().to_string();
    assert!(e.contains("variable u") && e.contains("claim"), "{e}");
    // An element claiming more bytes than the file has.
    let mut b = mat(&[matrix(6, &[1, 3], "u", &doubles(&[1.0, 2.0, 3.0]))]);
    b[132..136].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = mat::parse(p(), &b).unwrap_err().to_string();
    assert!(e.contains("truncated") && e.contains("claims"), "{e}");
}

#[test]
fn mat_nesting_and_compression_bombs_are_refused() {
    // Structs nested 40 deep: refused at MAX_DEPTH, no stack overflow.
    // A struct's field name length (a small element) and its one field name.
    let names = |n: &str| {
        let mut out = ((4u32 << 16) | 5).to_le_bytes().to_vec();
        out.extend(8i32.to_le_bytes());
        let mut f = n.as_bytes().to_vec();
        f.resize(8, 0);
        out.extend(elem(1, &f));
        out
    };
    let mut inner = matrix(6, &[1, 2], "", &doubles(&[1.0, 2.0]));
    for _ in 0..40 {
        inner = matrix(2, &[1, 1], "", &[names("a"), inner].concat());
    }
    let b = mat(&[inner]);
    let e = mat::parse(p(), &b).unwrap_err().to_string();
    assert!(e.contains("nested more than"), "{e}");
    // 20 MB of zeros deflated to some 20 kB: more than 64 times the file.
    let body = [vec![0u8; 8], vec![0u8; 20 << 20]].concat();
    let z = miniz_oxide::deflate::compress_to_vec_zlib(&body, 6);
    let mut b = header();
    b.extend(15u32.to_le_bytes());
    b.extend((z.len() as u32).to_le_bytes());
    b.extend(&z);
    let e = mat::parse(p(), &b).unwrap_err().to_string();
    assert!(e.contains("does not inflate"), "{e}");
}

/// A .npy file's bytes (format 1.0) with `header` padded as numpy pads it.
fn npy(header: &str, data: &[u8]) -> Vec<u8> {
    let mut h = header.to_string();
    while (10 + h.len() + 1) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend((h.len() as u16).to_le_bytes());
    b.extend(h.as_bytes());
    b.extend(data);
    b
}

#[test]
fn npy_orders_and_byte_orders() {
    let data: Vec<u8> = [1.0f64, 2.0, 3.0, 10.0, 20.0, 30.0]
        .iter()
        .flat_map(|x| x.to_be_bytes())
        .collect();
    let b = npy(
        "{'descr': '>f8', 'fortran_order': True, 'shape': (3, 2), }",
        &data,
    );
    let a = npy::parse(p(), "", &b).unwrap();
    assert_eq!(
        a.columns(),
        vec![vec![1.0, 2.0, 3.0], vec![10.0, 20.0, 30.0]]
    );
    let data: Vec<u8> = [1.0f32, 10.0, 2.0, 20.0]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let b = npy(
        "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), }",
        &data,
    );
    assert_eq!(
        npy::parse(p(), "", &b).unwrap().columns(),
        vec![vec![1.0, 2.0], vec![10.0, 20.0]]
    );
    // A header claiming more bytes than the file has.
    let mut b = npy(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }",
        &[0; 16],
    );
    b[8..10].copy_from_slice(&u16::MAX.to_le_bytes());
    let e = npy::parse(p(), "array u", &b).unwrap_err().to_string();
    assert!(e.contains("array u") && e.contains("truncated"), "{e}");
    // A shape whose size overflows.
    let b = npy(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (18446744073709551615, 2), }",
        &[0; 16],
    );
    let e = npy::parse(p(), "", &b).unwrap_err().to_string();
    assert!(e.contains("more than 2^64"), "{e}");
}

/// A zip archive of stored members, as numpy's savez writes them (without Zip64).
fn zip_of(members: &[(&str, &[u8])]) -> Vec<u8> {
    let (mut b, mut dir) = (Vec::new(), Vec::new());
    for (name, data) in members {
        let crc = crc32fast::hash(data);
        let off = b.len() as u32;
        let fields = |sig: u32| {
            let mut h = sig.to_le_bytes().to_vec();
            h.extend([20, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
            h.extend(crc.to_le_bytes());
            h.extend((data.len() as u32).to_le_bytes());
            h.extend((data.len() as u32).to_le_bytes());
            h.extend((name.len() as u16).to_le_bytes());
            h.extend([0, 0]);
            h
        };
        b.extend(fields(0x0403_4b50));
        b.extend(name.as_bytes());
        b.extend(*data);
        let mut c = 0x0201_4b50u32.to_le_bytes().to_vec();
        c.extend([20, 0]);
        c.extend(&fields(0)[4..]);
        c.extend([0u8; 10]);
        c.extend(off.to_le_bytes());
        c.extend(name.as_bytes());
        dir.extend(c);
    }
    let start = b.len() as u32;
    b.extend(&dir);
    b.extend(0x0605_4b50u32.to_le_bytes());
    b.extend([0, 0, 0, 0]);
    b.extend((members.len() as u16).to_le_bytes());
    b.extend((members.len() as u16).to_le_bytes());
    b.extend((dir.len() as u32).to_le_bytes());
    b.extend(start.to_le_bytes());
    b.extend([0, 0]);
    b
}

#[test]
fn zip_members_are_checked() {
    let a = npy(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }",
        &[0; 16],
    );
    let b = zip_of(&[("u.npy", &a)]);
    let e = zip::entries(p(), &b).unwrap();
    assert_eq!(e[0].name, "u.npy");
    assert_eq!(&*zip::extract(p(), &b, &e[0]).unwrap(), &a[..]);
    // A damaged byte fails the CRC.
    let mut bad_crc = b.clone();
    bad_crc[40] ^= 1;
    let err = zip::extract(p(), &bad_crc, &e[0]).unwrap_err().to_string();
    assert!(err.contains("member u.npy") && err.contains("CRC"), "{err}");
    // 60000 members claimed in a directory of one.
    let mut many = b.clone();
    let n = many.len();
    many[n - 12..n - 10].copy_from_slice(&60000u16.to_le_bytes());
    let err = zip::entries(p(), &many).unwrap_err().to_string();
    assert!(err.contains("60000 members claimed"), "{err}");
    // A deflated member claiming 2^40 bytes uncompressed.
    let mut big = e[0].clone();
    (big.method, big.usize) = (8, 1 << 40);
    let err = zip::extract(p(), &b, &big).unwrap_err().to_string();
    assert!(err.contains("claims 1099511627776 bytes"), "{err}");
}

/// A TDMS object for [`tdms_segment`]: path, (data type, values per chunk), properties.
type TdmsObj<'a> = (&'a str, Option<(u32, u64)>, &'a [u8]);

/// A TDMS segment: lead-in, metadata of `objs` (path, data type, values per chunk,
/// properties as raw bytes) and `raw` data.
fn tdms_segment(toc: u32, objs: &[TdmsObj<'_>], raw: &[u8]) -> Vec<u8> {
    let s = |x: &str| {
        [
            (x.len() as u32).to_le_bytes().to_vec(),
            x.as_bytes().to_vec(),
        ]
        .concat()
    };
    let mut m = (objs.len() as u32).to_le_bytes().to_vec();
    for (path, index, props) in objs {
        m.extend(s(path));
        match index {
            Some((ty, n)) => {
                m.extend(20u32.to_le_bytes());
                m.extend(ty.to_le_bytes());
                m.extend(1u32.to_le_bytes());
                m.extend(n.to_le_bytes());
            }
            None => m.extend(u32::MAX.to_le_bytes()),
        }
        m.extend(*props);
    }
    let mut b = b"TDSm".to_vec();
    b.extend(toc.to_le_bytes());
    b.extend(4713u32.to_le_bytes());
    b.extend(((m.len() + raw.len()) as u64).to_le_bytes());
    b.extend((m.len() as u64).to_le_bytes());
    b.extend(m);
    b.extend(raw);
    b
}

/// Properties `wf_increment` (f64) and `unit_string`.
fn props(dt: f64, unit: &str) -> Vec<u8> {
    let s = |x: &str| {
        [
            (x.len() as u32).to_le_bytes().to_vec(),
            x.as_bytes().to_vec(),
        ]
        .concat()
    };
    let mut v = 2u32.to_le_bytes().to_vec();
    v.extend(s("wf_increment"));
    v.extend(10u32.to_le_bytes());
    v.extend(dt.to_le_bytes());
    v.extend(s("unit_string"));
    v.extend(0x20u32.to_le_bytes());
    v.extend(s(unit));
    v
}

fn tdms_file(b: &[u8]) -> (tempfile::TempDir, std::path::PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("x.tdms");
    std::fs::write(&f, b).unwrap();
    (d, f)
}

#[test]
fn tdms_interleaved_chunks_and_index_reuse() {
    let pu = props(1e-3, "V");
    let py = props(1e-3, "um");
    let raw: Vec<u8> = [1.0f64, 10.0, 2.0, 20.0]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let toc = TOC_ALL | 1 << 5;
    let mut b = tdms_segment(
        toc,
        &[
            ("/'g'", None, &0u32.to_le_bytes()),
            ("/'g'/'u'", Some((10, 2)), &pu),
            ("/'g'/'y'", Some((10, 2)), &py),
        ],
        &raw,
    );
    // A second segment: raw data only, same objects (no metadata).
    let raw2: Vec<u8> = [3.0f64, 30.0, 4.0, 40.0]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let mut seg = b"TDSm".to_vec();
    seg.extend((1u32 << 3 | 1 << 5).to_le_bytes());
    seg.extend(4713u32.to_le_bytes());
    seg.extend((raw2.len() as u64).to_le_bytes());
    seg.extend(0u64.to_le_bytes());
    seg.extend(&raw2);
    b.extend(seg);
    let (_d, f) = tdms_file(&b);
    let (groups, skipped) = tdms::read(&f).unwrap();
    assert!(skipped.is_empty());
    let ch = finish(&f, groups, None).unwrap();
    assert_eq!(ch[0].name, "u");
    assert_eq!(ch[0].values, vec![1.0, 2.0, 3.0, 4.0]);
    assert_eq!(ch[1].values, vec![10.0, 20.0, 30.0, 40.0]);
    assert_eq!(
        (ch[0].unit.as_deref(), ch[0].sample_rate_hz),
        (Some("V"), 1000.0)
    );
}

const TOC_ALL: u32 = 1 << 1 | 1 << 2 | 1 << 3;

#[test]
fn tdms_hostile_claims_and_daqmx_are_refused() {
    let none = 0u32.to_le_bytes();
    // 2^62 values per chunk claimed in 16 bytes of raw data.
    let b = tdms_segment(
        TOC_ALL,
        &[("/'g'/'u'", Some((10, 1 << 62)), &none)],
        &[0; 16],
    );
    let (_d, f) = tdms_file(&b);
    let e = tdms::read(&f).unwrap_err().to_string();
    assert!(e.contains("claims more values"), "{e}");
    // A billion objects claimed in a few bytes of metadata.
    let mut b = tdms_segment(TOC_ALL, &[("/'g'/'u'", Some((10, 2)), &none)], &[0; 16]);
    b[28..32].copy_from_slice(&1_000_000_000u32.to_le_bytes());
    let (_d, f) = tdms_file(&b);
    let e = tdms::read(&f).unwrap_err().to_string();
    assert!(e.contains("1000000000 objects claimed"), "{e}");
    // DAQmx raw data.
    let mut b = tdms_segment(TOC_ALL, &[("/'g'/'u'", Some((10, 2)), &none)], &[0; 16]);
    let at = 28 + 4 + 4 + 8;
    b[at..at + 4].copy_from_slice(&0x6912_0000u32.to_le_bytes());
    let (_d, f) = tdms_file(&b);
    let e = tdms::read(&f).unwrap_err().to_string();
    assert!(e.contains("channel /'g'/'u'") && e.contains("DAQmx"), "{e}");
}

#[test]
fn finish_checks_the_time_vector() {
    let g = |t: Vec<f64>| Group {
        place: "the file's variables".into(),
        signals: vec![Signal {
            name: "u".into(),
            place: "variable u".into(),
            unit: None,
            values: vec![0.0; 4],
        }],
        time: Timebase::Vector("variable t".into(), t),
        t0_ns: None,
    };
    let e = finish(p(), vec![g(vec![0.0, 1.0, 2.0, 4.0])], None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("variable t") && e.contains("non-uniform"), "{e}");
    let e = finish(p(), vec![g(vec![0.0, 1.0, f64::NAN, 3.0])], None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not finite"), "{e}");
    let e = finish(p(), vec![g(vec![0.0, 1.0, 2.0])], None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("variable u") && e.contains("4 samples") && e.contains("has 3"),
        "{e}"
    );
    let ch = finish(p(), vec![g(vec![0.0, 0.5, 1.0, 1.5])], None).unwrap();
    assert_eq!(ch[0].sample_rate_hz, 2.0);
    let mut none = g(vec![]);
    none.time = Timebase::None;
    let e = finish(p(), vec![none], None).unwrap_err().to_string();
    assert!(e.contains("--sample-rate"), "{e}");
}
