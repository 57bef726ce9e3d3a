use super::*;
use crate::coords::Wgs84;
use crate::mission::VehicleKind;
use crate::pipeline::{MissionRequest, Terrain, plan_mission};
use crate::terrain::{ElevationGrid, LocalFrame};

/// Decode a PNG into (width, height, RGB bytes).
fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut r = dec.read_info().expect("a PNG header");
    let mut buf = vec![0; r.output_buffer_size().expect("sized")];
    let info = r.next_frame(&mut buf).expect("PNG data");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn pixel(img: &(u32, u32, Vec<u8>), x: i32, y: i32) -> [u8; 3] {
    assert!(
        x >= 0 && y >= 0 && (x as u32) < img.0 && (y as u32) < img.1,
        "({x}, {y}) off the picture"
    );
    let i = ((y as u32 * img.0 + x as u32) * 3) as usize;
    [img.2[i], img.2[i + 1], img.2[i + 2]]
}

fn close(a: [u8; 3], b: [u8; 3], tol: i32) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (*x as i32 - y as i32).abs() <= tol)
}

const CELL_M: f64 = 30.0;

/// A 240 x 160 grid of 30 m cells centred near Mt Rainier: a plain at 300 m with a
/// round hill, and a 10 x 10 cell hole of unknown ground whose centre is returned.
fn terrain() -> (Terrain, (f64, f64), (f64, f64)) {
    let frame = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    let (cx, cy) = frame.to_local(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    let (w, h) = (240usize, 160usize);
    let (x0, y0) = (cx - 0.5 * w as f64 * CELL_M, cy + 0.5 * h as f64 * CELL_M);
    let mut z = vec![300.0f32; w * h];
    for r in 0..h {
        for c in 0..w {
            let (dx, dy) = (c as f64 - 120.0, r as f64 - 80.0);
            z[r * w + c] += (900.0 * (-(dx * dx + dy * dy) / 400.0).exp()) as f32;
            if (30..40).contains(&c) && (100..110).contains(&r) {
                z[r * w + c] = f32::NAN;
            }
        }
    }
    let hole = (x0 + 35.0 * CELL_M, y0 - 105.0 * CELL_M);
    let grid = ElevationGrid::new(x0, y0, CELL_M, w, h, z);
    (Terrain::from_parts(grid, frame), (cx, cy), hole)
}

/// A hand-made scene: one straight leg west to east south of the hill, climbing
/// from 1000 m to 2000 m AMSL, with nothing else drawn on it.
fn leg_scene(t: &Terrain, (cx, cy): (f64, f64)) -> Scene<'_> {
    let (xa, xb, y) = (cx - 2500.0, cx + 2500.0, cy - 1500.0);
    let n = 500;
    let flown = (0..=n)
        .map(|k| {
            let f = k as f64 / n as f64;
            FlownSample {
                x_m: xa + f * (xb - xa),
                y_m: y,
                dist_m: f * (xb - xa),
                alt_amsl_m: 1000.0 + 1000.0 * f,
                ground_m: 300.0,
            }
        })
        .collect();
    Scene {
        name: "leg".into(),
        grid: &t.grid,
        ground: t.ground(),
        frame: &t.frame,
        clearance_m: 100.0,
        waypoints: Vec::new(),
        flown,
        route: None,
        marks: Vec::new(),
        min_clearance: None,
    }
}

#[test]
fn the_route_is_drawn_where_its_coordinates_are_in_its_altitude_colour() {
    let (t, c, hole) = terrain();
    let scene = leg_scene(&t, c);
    let (png, l) = map_png_with_layout(&scene).unwrap();
    let img = decode(&png);
    assert_eq!((img.0, img.1), MAP_SIZE);
    // One scale for both axes, so the 5 km leg is 5 km / m_per_px long on the map.
    let (a, b) = (
        l.to_px(c.0 - 2500.0, c.1 - 1500.0),
        l.to_px(c.0 + 2500.0, c.1 - 1500.0),
    );
    assert!((b.0 - a.0 - 5000.0 / l.m_per_px).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-9);
    // Along the leg, one pixel off its centre line (the centre is the thin white line of
    // the path as flown), the colour is the altitude's: 1000 m is the low end of the
    // ramp, 1500 m its middle, 2000 m its high end.
    for (f, want) in [
        (0.02, ALT_RAMP[0].1),
        (0.5, ALT_RAMP[2].1),
        (0.98, ALT_RAMP[4].1),
    ] {
        let x = c.0 - 2500.0 + f * 5000.0;
        let (px, py) = l.to_px(x, c.1 - 1500.0);
        let (px, py) = (px.round() as i32, py.round() as i32);
        let found = (-2..=2).any(|dy| close(pixel(&img, px, py + dy), want, 12));
        assert!(
            found,
            "no route colour {want:?} at {f} of the leg ({px}, {py})"
        );
        // 40 px north of the leg is terrain, not route.
        assert!(!close(pixel(&img, px, py - 40), want, 12));
    }
    // The DEM's hole of unknown ground is grey where its coordinates say, and the
    // plain next to it is not.
    let (hx, hy) = l.to_px(hole.0, hole.1);
    assert_eq!(
        pixel(&img, hx.round() as i32, hy.round() as i32),
        [205, 205, 205]
    );
    let beside = l.to_px(hole.0 + 12.0 * CELL_M, hole.1);
    assert_ne!(
        pixel(&img, beside.0.round() as i32, beside.1.round() as i32),
        [205, 205, 205]
    );
}

#[test]
fn nothing_is_drawn_outside_the_frame_and_the_labels_are_text() {
    let (t, c) = {
        let (t, c, _) = terrain();
        (t, c)
    };
    let mut scene = leg_scene(&t, c);
    // The path runs far off the DEM: the map grows, and still everything coloured
    // (route, terrain, tints) stays inside the plot frame; outside it are only the
    // black and grey of the frame, the ticks and the labels on white.
    for s in scene.flown.iter_mut() {
        s.x_m += 0.7 * (s.x_m - c.0);
    }
    scene.waypoints.push(FlownWaypoint {
        x_m: c.0 + 6000.0,
        y_m: c.1 - 1500.0,
        alt_amsl_m: 2000.0,
        item: 7,
        loiter_radius_m: Some(400.0),
    });
    let (png, l) = map_png_with_layout(&scene).unwrap();
    let img = decode(&png);
    let mut dark_in_title = 0;
    for y in 0..img.1 as i32 {
        for x in 0..img.0 as i32 {
            let inside = x >= l.plot_x_px - 1
                && x <= l.plot_x_px + l.plot_w_px
                && y >= l.plot_y_px - 1
                && y <= l.plot_y_px + l.plot_h_px;
            if inside {
                continue;
            }
            let p = pixel(&img, x, y);
            assert!(
                p[0] == p[1] && p[1] == p[2],
                "colour {p:?} outside the frame at ({x}, {y})"
            );
            if y < l.plot_y_px - 4 && p[0] < 100 {
                dark_in_title += 1;
            }
        }
    }
    // The title really is drawn with the shipped font (not an empty band).
    assert!(dark_in_title > 200, "title has {dark_in_title} dark pixels");
}

#[test]
fn a_large_dem_is_sampled_at_the_canvas_not_drawn_at_full_resolution() {
    // 4000 x 3000 cells: the map stays MAP_SIZE and samples the DEM once per pixel.
    let frame = LocalFrame::utm_for(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    let (cx, cy) = frame.to_local(Wgs84::new(46.9, -121.8).unwrap()).unwrap();
    let (w, h) = (4000usize, 3000usize);
    let z: Vec<f32> = (0..w * h).map(|i| (i % w) as f32 * 0.5).collect();
    let grid = ElevationGrid::new(cx - 2000.0 * 10.0, cy + 1500.0 * 10.0, 10.0, w, h, z);
    let t = Terrain::from_parts(grid, frame);
    let mut scene = leg_scene(&t, (cx, cy));
    // A path across the whole DEM, so the whole DEM is in view.
    scene.flown[0].x_m = cx - 20_000.0;
    scene.flown.last_mut().unwrap().x_m = cx + 20_000.0;
    let clock = std::time::Instant::now();
    let img = decode(&map_png(&scene).unwrap());
    assert_eq!((img.0, img.1), MAP_SIZE);
    assert!(clock.elapsed().as_secs_f64() < 3.0);
}

#[test]
fn plan_writes_three_pngs_of_the_documented_sizes() {
    let (t, (cx, cy), _) = terrain();
    let at = |x: f64, y: f64| t.frame.to_wgs84(x, y).unwrap();
    // Round the hill from west to east at a slice below its top.
    let mut req = MissionRequest::new(
        at(cx - 3000.0, cy),
        at(cx - 2900.0, cy),
        at(cx + 3000.0, cy),
        100.0,
        3000.0,
        VehicleKind::FixedWing,
    );
    req.skeleton_alt_amsl_m = Some(700.0);
    // A mission the check refuses is drawn too (that is when the pictures matter most).
    let planned = match plan_mission(&t, &req, &crate::pipeline::no_progress) {
        Ok(p) => p,
        Err(crate::pipeline::MissionError::Unsafe(p)) => *p,
        Err(e) => panic!("{e}"),
    };
    let scene = Scene::of_planned("hill", &t, &planned, &req).unwrap();
    assert_eq!(scene.marks.len(), 3);
    assert!(!scene.flown.is_empty() && !scene.waypoints.is_empty());
    // The profile's distances run along the path from 0, in order.
    assert_eq!(scene.flown[0].dist_m, 0.0);
    assert!(scene.flown.windows(2).all(|w| w[1].dist_m >= w[0].dist_m));
    let dir = tempfile::tempdir().unwrap();
    let p = write_pictures(&scene, dir.path()).unwrap();
    for (path, size) in [
        (&p.map, MAP_SIZE),
        (&p.profile, PROFILE_SIZE),
        (p.convergence.as_ref().unwrap(), CONVERGENCE_SIZE),
    ] {
        let img = decode(&std::fs::read(path).unwrap());
        assert_eq!((img.0, img.1), size, "{}", path.display());
    }
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["hill.convergence.png", "hill.map.png", "hill.profile.png"]
    );
}
