//! Every real sample file in `../shared/data/` loads, with counts checked against
//! values computed independently (pandas / ElementTree on the same files). Skips
//! with a message when the folder is absent (a user's fresh clone); CI has it.

use std::path::{Path, PathBuf};

use scene::commonroad::WindowOptions;
use scene::dataset::{self, ReadOptions};
use scene::{DatasetKind, ObjectType, TrackCategory, av1, av2, commonroad};

mod common;
use common::shared_data as data_dir;

/// (file, rows, tracks, city, AGENT track id, AV rows) from pandas.
const AV1: [(&str, usize, usize, &str, &str, usize); 24] = [
    (
        "1.csv",
        337,
        12,
        "PIT",
        "00000000-0000-0000-0000-000000070324",
        50,
    ),
    (
        "2.csv",
        647,
        26,
        "PIT",
        "00000000-0000-0000-0000-000000019293",
        50,
    ),
    (
        "3.csv",
        303,
        11,
        "PIT",
        "00000000-0000-0000-0000-000000029090",
        50,
    ),
    (
        "4.csv",
        1878,
        54,
        "MIA",
        "00000000-0000-0000-0000-000000023014",
        50,
    ),
    (
        "5.csv",
        813,
        29,
        "MIA",
        "00000000-0000-0000-0000-000000060252",
        50,
    ),
    (
        "6.csv",
        426,
        22,
        "PIT",
        "00000000-0000-0000-0000-000000011125",
        50,
    ),
    (
        "7.csv",
        1888,
        78,
        "MIA",
        "00000000-0000-0000-0000-000000016645",
        50,
    ),
    (
        "8.csv",
        649,
        23,
        "PIT",
        "00000000-0000-0000-0000-000000014215",
        50,
    ),
    (
        "9.csv",
        1120,
        49,
        "MIA",
        "00000000-0000-0000-0000-000000013113",
        50,
    ),
    (
        "10.csv",
        1266,
        101,
        "MIA",
        "00000000-0000-0000-0000-000000079520",
        50,
    ),
    (
        "11.csv",
        383,
        18,
        "PIT",
        "00000000-0000-0000-0000-000000011408",
        50,
    ),
    (
        "12.csv",
        936,
        43,
        "MIA",
        "00000000-0000-0000-0000-000000001227",
        50,
    ),
    (
        "14.csv",
        1003,
        65,
        "MIA",
        "00000000-0000-0000-0000-000000114859",
        50,
    ),
    (
        "15.csv",
        576,
        45,
        "PIT",
        "00000000-0000-0000-0000-000000003301",
        50,
    ),
    (
        "16.csv",
        1571,
        92,
        "MIA",
        "00000000-0000-0000-0000-000000215234",
        50,
    ),
    (
        "17.csv",
        453,
        21,
        "PIT",
        "00000000-0000-0000-0000-000000046334",
        50,
    ),
    (
        "19.csv",
        1137,
        41,
        "MIA",
        "00000000-0000-0000-0000-000000134242",
        50,
    ),
    (
        "20.csv",
        1053,
        43,
        "MIA",
        "00000000-0000-0000-0000-000000028502",
        50,
    ),
    (
        "21.csv",
        1100,
        30,
        "PIT",
        "00000000-0000-0000-0000-000000034784",
        50,
    ),
    (
        "22.csv",
        465,
        16,
        "PIT",
        "00000000-0000-0000-0000-000000001557",
        50,
    ),
    (
        "23.csv",
        862,
        35,
        "MIA",
        "00000000-0000-0000-0000-000000082808",
        50,
    ),
    (
        "24.csv",
        1256,
        42,
        "MIA",
        "00000000-0000-0000-0000-000000012981",
        50,
    ),
    (
        "25.csv",
        962,
        27,
        "PIT",
        "00000000-0000-0000-0000-000000215643",
        50,
    ),
    (
        "26.csv",
        717,
        33,
        "PIT",
        "00000000-0000-0000-0000-000000026652",
        50,
    ),
];

#[test]
fn argoverse1_csvs_load_with_expected_counts() {
    let Some(dir) = data_dir("argoverse1") else {
        return;
    };
    for (file, rows, tracks, city, agent, av_rows) in AV1 {
        let s = av1::read_scenario(&dir.join(file), None).expect(file);
        assert_eq!(s.steps(), 50, "{file}");
        assert!(s.has_future());
        assert_eq!((s.obs_steps, s.pred_steps), (20, 30));
        assert_eq!(s.tracks.len(), tracks, "{file}");
        let observed: usize = s.tracks.iter().map(|t| t.observed_count()).sum();
        assert_eq!(observed, rows, "{file}: one state per CSV row");
        assert_eq!(s.city, city);
        assert_eq!(s.focal_track().id, agent);
        assert_eq!(s.focal_track().category, TrackCategory::Focal);
        assert_eq!(s.focal_track().observed_count(), 50);
        let av: usize = s
            .tracks
            .iter()
            .filter(|t| t.category == TrackCategory::Av)
            .map(|t| t.observed_count())
            .sum();
        assert_eq!(av, av_rows);
        assert!(s.timestamps_s.windows(2).all(|w| w[1] > w[0]));
        assert_eq!(s.id, file.trim_end_matches(".csv"));
        assert!(s.map.is_none());
    }
}

#[test]
fn argoverse1_test_format_keeps_only_the_observed_part() {
    let Some(dir) = data_dir("argoverse1") else {
        return;
    };
    let text = std::fs::read_to_string(dir.join("1.csv")).expect("read");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    let rows: Vec<&str> = lines.collect();
    let mut stamps: Vec<f64> = rows
        .iter()
        .map(|l| l.split(',').next().expect("ts").parse().expect("f64"))
        .collect();
    stamps.sort_by(f64::total_cmp);
    stamps.dedup();
    let cut = stamps[19];
    let kept: Vec<&str> = rows
        .iter()
        .copied()
        .filter(|l| {
            l.split(',')
                .next()
                .and_then(|t| t.parse::<f64>().ok())
                .is_some_and(|t| t <= cut)
        })
        .collect();
    let obs = format!("{header}\n{}\n", kept.join("\n"));
    let s = av1::parse_scenario(std::path::Path::new("1_obs.csv"), obs.as_bytes(), None)
        .expect("test format");
    assert_eq!(s.steps(), 20);
    assert!(!s.has_future());
    assert_eq!(s.focal_track().observed_count(), 20);
}

#[test]
fn argoverse2_scenarios_and_maps_load() {
    let Some(dir) = data_dir("argoverse2") else {
        return;
    };
    // (folder prefix, tracks, focal id, steps, city, rows, lane segments) from pyarrow / json.
    let expected = [
        ("0a0a2bb7", 40, "89320", 110, "pittsburgh", 1790, 53),
        ("0a0af725", 19, "9024", 50, "austin", 569, 134),
        ("0a1e6f0a", 58, "138951", 110, "austin", 2434, 71),
    ];
    let files = dataset::list_files(&dir, DatasetKind::Av2).expect("list");
    assert_eq!(files.len(), 3);
    for ((prefix, tracks, focal, steps, city, rows, lanes), file) in
        expected.into_iter().zip(&files)
    {
        let s = av2::read_scenario(file).expect("av2");
        assert!(s.id.starts_with(prefix), "{} vs {prefix}", s.id);
        assert_eq!(s.tracks.len(), tracks);
        assert_eq!(s.focal_track().id, focal);
        assert_eq!(s.steps(), steps);
        assert_eq!(s.has_future(), steps == 110);
        assert_eq!(s.city, city);
        assert_eq!(
            s.tracks.iter().map(|t| t.observed_count()).sum::<usize>(),
            rows
        );
        let map = s.map.as_ref().expect("map");
        assert_eq!(map.len(), lanes);
        assert!(
            s.focal_track()
                .states
                .iter()
                .flatten()
                .all(|st| st.heading_rad.is_some())
        );
        assert!((s.timestamps_s[1] - s.timestamps_s[0] - 0.1).abs() < 1e-6);
        // Lanes near the focal agent's last observed position exist.
        let last = s.focal_track().position(s.obs_steps - 1).expect("observed");
        assert!(
            !map.lanes_within(last, 10.0).is_empty(),
            "{prefix}: no lane within 10 m"
        );
        assert!(s.tracks.iter().any(|t| t.category == TrackCategory::Av));
    }
}

#[test]
fn argoverse2_centerline_from_boundaries_matches_the_given_one() {
    let Some(dir) = data_dir("argoverse2") else {
        return;
    };
    // The real maps carry centerlines: recompute them from the boundaries and compare.
    let files = dataset::list_files(&dir, DatasetKind::Av2).expect("list");
    let s = av2::read_scenario(&files[0]).expect("av2");
    let map = s.map.as_ref().expect("map");
    let mut worst: f64 = 0.0;
    for lane in map.lanes() {
        let (l, r) = (
            lane.left_boundary.as_ref().expect("left"),
            lane.right_boundary.as_ref().expect("right"),
        );
        let mid = scene::midline(l, r);
        let n = lane.centerline.len();
        let resampled = scene::resample_by_arc_length(&mid, n);
        for (a, b) in resampled.iter().zip(&lane.centerline) {
            worst = worst.max(a.distance(*b));
        }
    }
    assert!(worst < 0.5, "computed centerline deviates by {worst} m");
}

#[test]
fn commonroad_scenes_load_and_window() {
    let Some(dir) = data_dir("commonroad") else {
        return;
    };
    // (file, lanelets, dynamic obstacles, time steps, scenarios) from ElementTree.
    let expected = [
        ("DEU_A9-3_1_T-1.xml", 32, 9, 31, 14),
        ("USA_Lanker-1_1_T-1.xml", 91, 24, 41, 0),
        ("USA_Peach-4_8_T-1.xml", 79, 9, 61, 10),
        ("USA_US101-3_3_T-1.xml", 12, 12, 32, 0),
        ("USA_US101-4_1_T-1.xml", 12, 22, 101, 50),
    ];
    for (file, lanelets, obstacles, steps, scenarios) in expected {
        let path = dir.join(file);
        let scene = commonroad::read_scene(&path).expect(file);
        assert_eq!(scene.map.len(), lanelets, "{file}");
        assert_eq!(scene.tracks.len(), obstacles, "{file}");
        assert_eq!(scene.steps, steps, "{file}");
        let windows = commonroad::read_scenarios(&path, &WindowOptions::default()).expect(file);
        assert_eq!(windows.len(), scenarios, "{file}");
        for w in &windows {
            assert_eq!(w.steps(), w.obs_steps + w.pred_steps);
            assert_eq!(w.focal_track().observed_count(), w.steps());
            assert!(w.focal_track().object_type == ObjectType::Vehicle);
            assert!(w.tracks.iter().all(|t| t.states.len() == w.steps()));
        }
    }
    // 0.2 s steps: 10 + 15 steps, never interpolated.
    let a9 = commonroad::read_scenarios(&dir.join("DEU_A9-3_1_T-1.xml"), &WindowOptions::default())
        .expect("a9");
    assert_eq!((a9[0].obs_steps, a9[0].pred_steps), (10, 15));
    let us101 = commonroad::read_scenarios(
        &dir.join("USA_US101-4_1_T-1.xml"),
        &WindowOptions::default(),
    )
    .expect("us101");
    assert_eq!((us101[0].obs_steps, us101[0].pred_steps), (20, 30));
}

#[test]
fn whole_folders_scan_without_failures() {
    for (sub, kind, scenarios) in [
        ("argoverse1", DatasetKind::Av1, 24),
        ("argoverse2", DatasetKind::Av2, 3),
        ("commonroad", DatasetKind::CommonRoad, 74),
    ] {
        let Some(dir) = data_dir(sub) else { return };
        assert_eq!(dataset::detect(&dir).expect("detect"), kind);
        let files = dataset::list_files(&dir, kind).expect("list");
        let count = std::sync::atomic::AtomicUsize::new(0);
        let failures =
            dataset::for_each_file(&files, kind, &ReadOptions::default(), false, |_, s| {
                count.fetch_add(s.len(), std::sync::atomic::Ordering::Relaxed);
            });
        assert!(failures.is_empty(), "{sub}: {failures:?}");
        assert_eq!(count.into_inner(), scenarios, "{sub}");
    }
}

/// The scenario files re-encoded with every codec a dataset tool writes by
/// default (polars: zstd; pyarrow: snappy) read back to the same scenario.
/// Copies the Argoverse 2 scenario `src` into `folder/<id>/` beside its map,
/// re-encoded with `codec`; with `double_timestep: Some(shift)`, the `timestep`
/// column is stored as DOUBLE instead of INT64 (as after a pandas round trip
/// through NaN), its first value plus `shift`.
fn rewrite_av2(
    src: &Path,
    folder: &Path,
    codec: parquet::basic::Compression,
    double_timestep: Option<f64>,
) -> PathBuf {
    use parquet::column::reader::ColumnReader;
    use parquet::column::writer::ColumnWriter;
    use parquet::file::properties::WriterProperties;
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::file::writer::SerializedFileWriter;

    let target = folder.join(src.parent().and_then(|p| p.file_name()).expect("id"));
    std::fs::create_dir_all(&target).expect("mkdir");
    for f in std::fs::read_dir(src.parent().expect("folder")).expect("list") {
        let f = f.expect("entry").path();
        if f.extension().is_some_and(|e| e == "json") {
            std::fs::copy(&f, target.join(f.file_name().expect("name"))).expect("map");
        }
    }
    let dst = target.join(src.file_name().expect("name"));
    let reader =
        SerializedFileReader::new(std::fs::File::open(src).expect("open")).expect("parquet");
    let mut schema = reader
        .metadata()
        .file_metadata()
        .schema_descr()
        .root_schema_ptr();
    if double_timestep.is_some() {
        let mut printed = Vec::new();
        parquet::schema::printer::print_schema(&mut printed, &schema);
        let printed = String::from_utf8(printed).expect("utf8");
        let line = printed
            .lines()
            .find(|l| l.contains(" timestep"))
            .unwrap_or_else(|| panic!("no timestep column in\n{printed}"));
        let altered = printed.replace(
            line,
            &format!(
                "{} DOUBLE timestep;",
                line.split_whitespace().next().expect("repetition")
            ),
        );
        schema = std::sync::Arc::new(
            parquet::schema::parser::parse_message_type(&altered).expect("schema"),
        );
    }
    let props = std::sync::Arc::new(WriterProperties::builder().set_compression(codec).build());
    let mut writer =
        SerializedFileWriter::new(std::fs::File::create(&dst).expect("create"), schema, props)
            .expect("writer");
    for g in 0..reader.num_row_groups() {
        let group = reader.get_row_group(g).expect("row group");
        let n = group.metadata().num_rows() as usize;
        let mut out = writer.next_row_group().expect("row group");
        for c in 0..group.num_columns() {
            let mut column = out.next_column().expect("column").expect("a column");
            let mut defs = Vec::with_capacity(n);
            macro_rules! copy {
                ($r:expr, $w:expr) => {{
                    let mut values = Vec::with_capacity(n);
                    $r.read_records(n, Some(&mut defs), None, &mut values)
                        .expect("read");
                    $w.write_batch(&values, Some(&defs), None).expect("write");
                }};
            }
            match (
                group.get_column_reader(c).expect("reader"),
                column.untyped(),
            ) {
                (ColumnReader::BoolColumnReader(mut r), ColumnWriter::BoolColumnWriter(w)) => {
                    copy!(r, w)
                }
                (ColumnReader::Int32ColumnReader(mut r), ColumnWriter::Int32ColumnWriter(w)) => {
                    copy!(r, w)
                }
                (ColumnReader::Int64ColumnReader(mut r), ColumnWriter::Int64ColumnWriter(w)) => {
                    copy!(r, w)
                }
                (ColumnReader::Int64ColumnReader(mut r), ColumnWriter::DoubleColumnWriter(w)) => {
                    let mut values: Vec<i64> = Vec::with_capacity(n);
                    r.read_records(n, Some(&mut defs), None, &mut values)
                        .expect("read");
                    let mut doubles: Vec<f64> = values.iter().map(|&v| v as f64).collect();
                    doubles[0] += double_timestep.unwrap_or(0.0);
                    w.write_batch(&doubles, Some(&defs), None).expect("write");
                }
                (ColumnReader::FloatColumnReader(mut r), ColumnWriter::FloatColumnWriter(w)) => {
                    copy!(r, w)
                }
                (ColumnReader::DoubleColumnReader(mut r), ColumnWriter::DoubleColumnWriter(w)) => {
                    copy!(r, w)
                }
                (
                    ColumnReader::ByteArrayColumnReader(mut r),
                    ColumnWriter::ByteArrayColumnWriter(w),
                ) => copy!(r, w),
                _ => panic!("column {c}: a type the AV2 schema does not use"),
            }
            column.close().expect("close column");
        }
        out.close().expect("close row group");
    }
    writer.close().expect("close");
    dst
}

#[test]
fn argoverse2_parquet_reads_with_every_common_codec() {
    use parquet::basic::{Compression, GzipLevel, ZstdLevel};

    let Some(dir) = data_dir("argoverse2") else {
        return;
    };
    let files = dataset::list_files(&dir, DatasetKind::Av2).expect("list");
    let src = &files[0];
    let original = av2::read_scenario(src).expect("av2");
    let tmp = tempfile::tempdir().expect("tempdir");
    let cases = [
        (Compression::ZSTD(ZstdLevel::default()), None),
        (Compression::LZ4_RAW, None),
        (Compression::GZIP(GzipLevel::default()), None),
        (Compression::UNCOMPRESSED, None),
        // Integers stored as doubles read as the integers they are.
        (Compression::SNAPPY, Some(0.0)),
    ];
    for (codec, double_timestep) in cases {
        let folder = tmp
            .path()
            .join(format!("{codec:?}_{double_timestep:?}").replace(['(', ')', ' ', '.'], "_"));
        let dst = rewrite_av2(src, &folder, codec, double_timestep);
        let again = av2::read_scenario(&dst).unwrap_or_else(|e| panic!("{codec:?}: {e}"));
        assert_eq!(again.tracks.len(), original.tracks.len(), "{codec:?}");
        assert_eq!(again.timestamps_s, original.timestamps_s, "{codec:?}");
        for (a, b) in again.tracks.iter().zip(&original.tracks) {
            assert_eq!(a.id, b.id);
            assert_eq!(a.states, b.states, "{codec:?}: track {}", a.id);
        }
    }
    // A timestep that is not whole is an error at its row.
    let dst = rewrite_av2(
        src,
        &tmp.path().join("fractional"),
        Compression::SNAPPY,
        Some(0.5),
    );
    let e = av2::read_scenario(&dst).expect_err("fractional timestep");
    assert_eq!(e.location, scene::Location::Record("row 0".into()), "{e}");
    assert!(e.to_string().contains("timestep"), "{e}");
}
