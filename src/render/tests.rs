use super::*;
use crate::coords::Wgs84;
use crate::mission::flight::FlightPart;
use crate::mission::{Firmware, VehicleKind};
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
                part: FlightPart::Leg(0),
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
        skeleton_m: Vec::new(),
        drape: None,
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
    skeleton_is_in_the_free_area_and_drawn_where_it_is(&t, &scene, &req);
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

/// A GeoTIFF in WGS84 (a CRS other than the scene's UTM frame), 3 bands of 8 bits,
/// covering `west..east` x `south..north` degrees: red west of `split_lon`, blue east.
fn red_blue_geotiff(
    path: &std::path::Path,
    (west, east, south, north): (f64, f64, f64, f64),
    split_lon: f64,
) {
    use gdal::DriverManager;
    use gdal::raster::Buffer;
    let (w, h) = (400usize, 120usize);
    let (dx, dy) = ((east - west) / w as f64, (north - south) / h as f64);
    let drv = DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut ds = drv.create_with_band_type::<u8, _>(path, w, h, 3).unwrap();
    ds.set_geo_transform(&[west, dx, 0.0, north, 0.0, -dy])
        .unwrap();
    ds.set_spatial_ref(&gdal::spatial_ref::SpatialRef::from_epsg(4326).unwrap())
        .unwrap();
    let red_west = |c: usize| west + (c as f64 + 0.5) * dx < split_lon;
    for (b, (west_v, east_v)) in [(255u8, 0u8), (0, 0), (0, 255)].into_iter().enumerate() {
        let data: Vec<u8> = (0..w * h)
            .map(|i| if red_west(i % w) { west_v } else { east_v })
            .collect();
        let mut band = ds.rasterband(b + 1).unwrap();
        band.write((0, 0), (w, h), &mut Buffer::new((w, h), data))
            .unwrap();
    }
}

#[test]
fn an_imagery_drape_puts_the_image_colours_where_its_georeference_says() {
    let (t, c, _) = terrain();
    let mut scene = leg_scene(&t, c);
    // The leg runs at cy - 1500 m; the image covers a band south of it on the flat
    // plain (the hill is 2 km away) and beyond the DEM's south edge (cy - 2400 m),
    // split at the longitude of the map's centre line.
    let ll = |x: f64, y: f64| t.frame.to_wgs84(x, y).unwrap();
    let (sw, ne) = (
        ll(c.0 - 2000.0, c.1 - 3000.0),
        ll(c.0 + 2000.0, c.1 - 1800.0),
    );
    let dem_south_m = t.grid.extent_m().1;
    let split_lon = ll(c.0, c.1 - 2600.0).lon_deg;
    let dir = tempfile::tempdir().unwrap();
    let tif = dir.path().join("red_blue.tif");
    red_blue_geotiff(
        &tif,
        (sw.lon_deg, ne.lon_deg, sw.lat_deg, ne.lat_deg),
        split_lon,
    );
    let img = Imagery::open(&tif).unwrap();
    let cover = scene.drape_imagery(&img).unwrap();
    assert!(cover > 0.05 && cover < 0.5, "coverage {cover}");
    let (png, l) = map_png_with_layout(&scene).unwrap();
    let pic = decode(&png);
    // Every plot pixel of a grid over the image's area (and around it): red west of
    // the split and blue east of it, by the pixel centre's longitude and latitude from
    // the frame's own inverse projection; elsewhere the terrain's tint, neither.
    let (mut red, mut blue, mut tint) = (0, 0, 0);
    for row in (l.plot_y_px..l.plot_y_px + l.plot_h_px).step_by(7) {
        for col in (l.plot_x_px..l.plot_x_px + l.plot_w_px).step_by(7) {
            let (x, y) = l.to_m(col, row);
            // Clear of the leg and the legend and scale bar, on the flat plain.
            if (y - (c.1 - 1500.0)).abs() < 150.0 || (x - c.0).hypot(y - c.1) < 1500.0 {
                continue;
            }
            let legend_or_scale = col < l.plot_x_px + 260;
            let north_arrow = col > l.plot_x_px + l.plot_w_px - 70 && row < l.plot_y_px + 90;
            if legend_or_scale || north_arrow {
                continue;
            }
            let p = ll(x, y);
            // A map pixel from an edge of the image is too close to call.
            let near = l.m_per_px;
            let inside = |a: f64, lo: f64, hi: f64, m_per_deg: f64| {
                (a - lo) * m_per_deg > near && (hi - a) * m_per_deg > near
            };
            let m_per_deg_lat = 111_000.0;
            let m_per_deg_lon = 111_000.0 * p.lat_deg.to_radians().cos();
            let on_image = inside(p.lon_deg, sw.lon_deg, ne.lon_deg, m_per_deg_lon)
                && inside(p.lat_deg, sw.lat_deg, ne.lat_deg, m_per_deg_lat);
            let off_image = p.lon_deg < sw.lon_deg - 2.0 * near / m_per_deg_lon
                || p.lon_deg > ne.lon_deg + 2.0 * near / m_per_deg_lon
                || p.lat_deg < sw.lat_deg - 2.0 * near / m_per_deg_lat
                || p.lat_deg > ne.lat_deg + 2.0 * near / m_per_deg_lat;
            let split_m = (p.lon_deg - split_lon) * m_per_deg_lon;
            let px = pixel(&pic, col, row).map(i32::from);
            // On flat ground the image is multiplied by the flat hillshade (0.35 +
            // 0.75 sin 45°: 0.88), so pure red becomes about 224, 0, 0.
            // Where the DEM has no height there is no hillshade: the image shows
            // faintly through the grey (a third of it, two thirds grey 205).
            let no_ground = y < dem_south_m - near;
            if (y - dem_south_m).abs() <= near {
                continue;
            }
            let (is_red, is_blue) = if no_ground {
                (
                    close(px.map(|v| v as u8), [221, 137, 137], 1),
                    close(px.map(|v| v as u8), [137, 137, 221], 1),
                )
            } else {
                (
                    px[0] > 200 && px[0] < 240 && px[1] < 20 && px[2] < 20,
                    px[2] > 200 && px[2] < 240 && px[0] < 20 && px[1] < 20,
                )
            };
            if on_image && split_m < -near {
                assert!(is_red, "{px:?} at ({col}, {row}) west of the split");
                red += 1;
            } else if on_image && split_m > near {
                assert!(is_blue, "{px:?} at ({col}, {row}) east of the split");
                blue += 1;
            } else if off_image && !no_ground {
                assert!(
                    !is_red && !is_blue && px[1] > px[2],
                    "{px:?} at ({col}, {row}) off the image is not the terrain's tint"
                );
                tint += 1;
            }
        }
    }
    assert!(
        red > 100 && blue > 100 && tint > 1000,
        "{red} {blue} {tint}"
    );
}

#[test]
fn imagery_that_is_not_an_rgb_image_is_refused_with_a_reason() {
    let dir = tempfile::tempdir().unwrap();
    let one_band = dir.path().join("dem.tif");
    {
        let drv = gdal::DriverManager::get_driver_by_name("GTiff").unwrap();
        let mut ds = drv
            .create_with_band_type::<u8, _>(&one_band, 4, 4, 1)
            .unwrap();
        ds.set_geo_transform(&[0.0, 1.0, 0.0, 0.0, 0.0, -1.0])
            .unwrap();
    }
    let e = Imagery::open(&one_band).unwrap_err().to_string();
    assert!(e.contains("1 band"), "{e}");
    let e = Imagery::open(&dir.path().join("missing.tif"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no such file"), "{e}");
}

/// ArduPilot plane mission on the plain north of the hill: home at 300 m, take-off to
/// 50 m, a NAV_LOITER_TO_ALT helix of `radius_m` climbing to 650 m above home, then a
/// waypoint 4 km east at that altitude.
fn helix_mission(t: &Terrain, (cx, cy): (f64, f64), radius_m: f64) -> crate::mission::Mission {
    let ll = |x: f64, y: f64| t.frame.to_wgs84(x, y).unwrap();
    let (home, helix, wp) = (
        ll(cx - 3200.0, cy + 1500.0),
        ll(cx - 1500.0, cy + 1500.0),
        ll(cx + 2500.0, cy + 1500.0),
    );
    let text = format!(
        "QGC WPL 110\n\
         0\t1\t0\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t300\t1\n\
         1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t50\t1\n\
         2\t0\t3\t31\t1\t{radius_m}\t0\t0\t{:.8}\t{:.8}\t650\t1\n\
         3\t0\t3\t16\t0\t0\t0\t0\t{:.8}\t{:.8}\t650\t1\n",
        home.lat_deg, home.lon_deg, helix.lat_deg, helix.lon_deg, wp.lat_deg, wp.lon_deg
    );
    crate::formats::Format::Waypoints
        .parse(&text, Firmware::ArduPilot)
        .unwrap()
}

#[test]
fn the_profile_draws_a_helix_as_flown_its_climb_spread_over_the_length_of_its_turns() {
    let (t, c, _) = terrain();
    let mission = helix_mission(&t, c, 200.0);
    let aircraft = crate::mission::Aircraft::defaults(VehicleKind::FixedWing);
    let climb_deg = 10.0;
    let settings = crate::mission::flight::FlightSettings {
        turn_radius_m: 150.0,
        climb_deg,
        descent_deg: climb_deg,
        rtl_alt_above_home_m: None,
        rtl_loiter_radius_m: 200.0,
    };
    let scene =
        Scene::of_mission("helix", &t, &mission, &aircraft, &settings, 100.0, None).unwrap();
    // Climbing 600 m (350 to 950 m AMSL) at 10° takes 600 / tan 10° = 3403 m of flight:
    // 2.7 turns of the 200 m circle (1257 m a turn).
    let climb_m = 600.0 / climb_deg.to_radians().tan();
    // The helix's samples, from the point where it joins the leg before it (which
    // that leg's samples hold) to its last.
    let k0 = scene
        .flown
        .iter()
        .position(|s| matches!(s.part, FlightPart::Helix(_)))
        .unwrap();
    let k1 = scene
        .flown
        .iter()
        .rposition(|s| matches!(s.part, FlightPart::Helix(_)))
        .unwrap();
    let on_helix = &scene.flown[k0 - 1..=k1];
    let (first, last) = (&on_helix[0], &on_helix[on_helix.len() - 1]);
    assert!((first.alt_amsl_m - 350.0).abs() < 1e-6 && (last.alt_amsl_m - 950.0).abs() < 1e-6);
    assert!(last.dist_m - first.dist_m >= climb_m - 1.0);
    let centre = t
        .frame
        .to_local(Wgs84::new(mission.items[1].lat_deg(), mission.items[1].lon_deg()).unwrap())
        .unwrap();
    for s in on_helix {
        let r = (s.x_m - centre.0).hypot(s.y_m - centre.1);
        assert!(
            (r - 200.0).abs() < 1.0,
            "a helix sample {r:.1} m from its centre"
        );
    }
    // In the picture: the route's line is between 370 and 930 m AMSL (well inside the
    // climb, clear of the markers at its ends) over the climb's share of the 3403 m.
    let (png, l) = profile_png_with_layout(&scene).unwrap();
    let pic = decode(&png);
    assert_eq!((pic.0, pic.1), PROFILE_SIZE);
    let route = [20, 70, 200];
    let (top, bottom) = (l.to_px(0.0, 930.0).1, l.to_px(0.0, 370.0).1);
    let climbing: Vec<i32> = (0..pic.0 as i32)
        .filter(|&x| {
            (top.ceil() as i32..=bottom.floor() as i32).any(|y| close(pixel(&pic, x, y), route, 10))
        })
        .collect();
    let want_px = climb_m * (930.0 - 370.0) / 600.0 * l.px_per_m;
    let got_px = (climbing[climbing.len() - 1] - climbing[0] + 1) as f64;
    assert!(
        (got_px - want_px).abs() <= 3.0 + 0.01 * want_px,
        "the climb spans {got_px} px, {want_px:.1} px expected"
    );
    // One run of columns (the climb is drawn as one rising line, not as points).
    assert_eq!(climbing.len() as f64, got_px);
    // It starts where the helix does: after the take-off and the leg to the circle.
    let start_px = l.to_px(first.dist_m, 0.0).0;
    let expect_start = start_px + climb_m * (370.0 - 350.0) / 600.0 * l.px_per_m;
    assert!(
        (climbing[0] as f64 - expect_start).abs() <= 3.0,
        "climb starts at column {}, {expect_start:.1} expected",
        climbing[0]
    );
}

/// The skeleton of a planned scene: in the free area at the route's slice (ground +
/// clearance below it, all across the lateral margin), round the hill, and drawn
/// in its dark blue where its coordinates say.
fn skeleton_is_in_the_free_area_and_drawn_where_it_is(
    t: &Terrain,
    scene: &Scene,
    req: &MissionRequest,
) {
    let slice_m = scene.route.unwrap().skeleton_alt_amsl_m;
    assert!(
        scene.skeleton_m.len() > 50,
        "{} segments",
        scene.skeleton_m.len()
    );
    for p in scene.skeleton_m.iter().flatten() {
        for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
            let m = req.lateral_margin_m;
            let g = t.grid.elevation_m(p[0] + dx * m, p[1] + dy * m).unwrap();
            assert!(
                g + req.clearance_m < slice_m,
                "skeleton at ({:.0}, {:.0}) over {g:.0} m ground at the {slice_m:.0} m slice",
                p[0],
                p[1]
            );
        }
    }
    let (png, l) = map_png_with_layout(scene).unwrap();
    let img = decode(&png);
    // Away from the route, the candidates and the marks (drawn over the skeleton) and
    // the legend, scale bar and north arrow, nearly every segment's midpoint is
    // skeleton blue (within a pixel: lines are drawn between rounded pixels).
    let r = scene.route.unwrap();
    let busy: Vec<(f64, f64)> = r
        .samples_m
        .iter()
        .chain(r.candidates.iter().flat_map(|c| c.control_points_m.iter()))
        .map(|p| l.to_px(p[0], p[1]))
        .chain(scene.marks.iter().map(|m| l.to_px(m.x_m, m.y_m)))
        .collect();
    let (mut seen, mut blue) = (0, 0);
    for seg in &scene.skeleton_m {
        let (x, y) = l.to_px(0.5 * (seg[0][0] + seg[1][0]), 0.5 * (seg[0][1] + seg[1][1]));
        let in_plot = x > (l.plot_x_px + 200) as f64
            && x < (l.plot_x_px + l.plot_w_px - 80) as f64
            && y > (l.plot_y_px + 100) as f64
            && y < (l.plot_y_px + l.plot_h_px - 60) as f64;
        if !in_plot || busy.iter().any(|b| (b.0 - x).hypot(b.1 - y) < 40.0) {
            continue;
        }
        seen += 1;
        let (cx, cy) = (x.round() as i32, y.round() as i32);
        let found = (-1..=1)
            .flat_map(|dx| (-1..=1).map(move |dy| (dx, dy)))
            .any(|(dx, dy)| close(pixel(&img, cx + dx, cy + dy), [20, 40, 140], 8));
        blue += found as usize;
    }
    assert!(
        seen > 20,
        "only {seen} skeleton segments clear of the overlays"
    );
    assert!(
        blue * 10 >= seen * 9,
        "{blue} of {seen} skeleton midpoints are skeleton blue"
    );
}
