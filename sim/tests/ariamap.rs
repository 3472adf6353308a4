//! ARIA `.map` worlds: reading hand-written maps, their objects and damage, writing any world as
//! one and reading it back.

use glam::DVec2;
use mmae_sim::ariamap::{self, AriaMapError, ObjectRole, RasterOptions};
use mmae_sim::generate::{self, GeneratorConfig};
use mmae_sim::world::{World, WorldError};
use mmae_sim::{BEAMS, Grid, Laser, LaserConfig, Pose};
use std::path::{Path, PathBuf};

/// A 6 m x 3 m room of points 100 mm apart (the scan's resolution), with a door gap, a table
/// of four legs, a MobileSim box, a forbidden line across the room and the keyword lines real
/// files carry.
fn room_map() -> String {
    let mut points = Vec::new();
    for x in (-3000..=3000).step_by(100) {
        points.push((x, -1500));
        // A door 0.9 m wide in the top wall.
        if !(1000..=1800).contains(&x) {
            points.push((x, 1500));
        }
    }
    for y in (-1400..=1400).step_by(100) {
        points.push((-3000, y));
    }
    // Table legs: four points.
    points.extend([(-1000, 500), (-400, 500), (-1000, 0), (-400, 0)]);
    let mut text = String::from(
        "2D-Map-Ex4\r\n\
         Sources: \r\n\
         MinPos: -3000 -1500\r\n\
         MaxPos: 3000 1500\r\n",
    );
    text += &format!("NumPoints: {}\r\n", points.len());
    text += "LineMinPos: 3000 -1500\r\nLineMaxPos: 3000 1500\r\nNumLines: 1\r\n\
             Resolution: 100\r\n\
             PointsAreSorted: true\r\nLinesAreSorted: false\r\n\
             Display: \"Room 12\"\r\n\
             OriginLatLongAlt: 0.000000 0.000000 0.000000\r\n\
             MapInfo: GoalType Name=Goal \"Label=A goal\"\r\n\
             MapInfo: SectorType Name=BoxObstacle Label=Sim_BoxObstacle Sim.Obstacle=yes\r\n\
             MapInfo: SectorType Name=Marker Sim.Obstacle=no\r\n\
             ObjectInfo: Robot \"tim\"\r\n\
             CustomInfo: something 1 2 3\r\n\
             RouteInfo: Route \"round\" 0\r\n\
             Cairn: Goal 2500 0 123 \"\" ICON \"by the box\"\r\n\
             Cairn: RobotHome -2000 -800 0 \"\" ICON \"home\"\r\n\
             Cairn: Dock 0 1000 -90 \"\" ICON \"dock\"\r\n\
             Cairn: BoxObstacle 0 0 0 \"\" ICON \"crate\" 1500 -1000 2000 -500\r\n\
             Cairn: Marker 0 0 0 \"\" ICON \"spot\" 0 0 500 500\r\n\
             Cairn: ForbiddenLine 0 0 0 \"\" ICON \"keep out\" 0 -1500 0 1500\r\n\
             Cairn: ForbiddenArea 0 0 0 \"\" ICON \"\" -2500 1000 -2000 1400\r\n\
             Cairn: Elevator 0 0 0 \"\" ICON \"lift\" 1 2 3 4\r\n\
             CairnInfo: \"home\" 1 2\r\n\
             \r\n\
             LINES\r\n\
             3000 -1500 3000 1500\r\n\
             DATA\r\n";
    for (x, y) in points {
        text += &format!("{x} {y}\r\n");
    }
    text
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn scan(grid: &Grid, pose: &Pose) -> [f32; BEAMS] {
    let mut ranges = [0.0; BEAMS];
    Laser::new(LaserConfig::default()).scan(grid, pose, &mut ranges);
    ranges
}

#[test]
fn a_room_of_points_and_lines_with_its_objects() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "room.map", &room_map());
    let map = ariamap::read(&path).unwrap();
    assert_eq!(map.intro, "2D-Map-Ex4");
    assert_eq!(map.resolution_m, Some(0.1));
    assert_eq!(map.lines.len(), 1);
    let roles: Vec<(&str, ObjectRole)> = map.objects.iter().map(|o| (o.kind.as_str(), o.role)).collect();
    assert_eq!(
        roles,
        [
            ("Goal", ObjectRole::Start { heading: false }),
            ("RobotHome", ObjectRole::Start { heading: true }),
            ("Dock", ObjectRole::Start { heading: true }),
            ("BoxObstacle", ObjectRole::Obstacle),
            ("Marker", ObjectRole::Other),
            ("ForbiddenLine", ObjectRole::Forbidden),
            ("ForbiddenArea", ObjectRole::Forbidden),
            ("Elevator", ObjectRole::Other),
        ]
    );
    assert_eq!(map.objects[0].name, "by the box");

    let world = World::resolve(path.to_str().unwrap()).unwrap();
    assert_eq!(world.name, "room");
    let g = &world.grid;
    assert_eq!(g.resolution(), 0.05);
    // Walls of points are solid: from inside, every beam ends at the walls, the box or a leg, or
    // leaves through the door.
    let home = world.start_poses[0];
    assert_eq!(home, Pose::new(-2.0, -0.8, 0.0));
    let mut through_door = 0;
    for (k, r) in scan(g, &home).iter().enumerate() {
        let dir = DVec2::from_angle(home.theta - std::f64::consts::FRAC_PI_2 + (k as f64).to_radians());
        let end = home.position() + dir * f64::from(*r);
        if end.y > 1.46 {
            let crossing = home.position() + dir * ((1.5 - home.y) / dir.y);
            assert!((0.95..1.85).contains(&crossing.x), "beam {k} leaves at {crossing}");
            through_door += 1;
        } else {
            assert!(end.x < 3.01 && end.x > -2.96 && end.y > -1.46, "beam {k} ends at {end}");
        }
    }
    assert!(through_door > 0);
    // The line is the east wall; the points are thickened to 0.1 m squares.
    assert!(g.is_occupied_at(DVec2::new(3.0, 0.0)) && !g.is_occupied_at(DVec2::new(2.9, 0.0)));
    assert!(g.is_occupied_at(DVec2::new(-2.96, 0.33)) && !g.is_occupied_at(DVec2::new(-2.9, 0.33)));
    // The door is open, the forbidden line is no wall, the box and the legs are matter.
    assert!(!g.is_occupied_at(DVec2::new(1.4, 1.5)));
    assert!(!g.is_occupied_at(DVec2::new(0.0, 0.7)));
    assert!(g.is_occupied_at(DVec2::new(1.75, -0.75)) && !g.is_occupied_at(DVec2::new(1.75, -0.4)));
    assert!(g.is_occupied_at(DVec2::new(-1.0, 0.5)) && !g.is_occupied_at(DVec2::new(-0.7, 0.25)));
    // The marker box is no obstacle.
    assert!(!g.is_occupied_at(DVec2::new(0.25, 0.25)));

    // Start poses: RobotHome, then Dock, then the goal, which looks the most open way.
    assert_eq!(world.start_poses.len(), 3);
    assert!((world.start_poses[1].theta + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    let goal = world.start_poses[2];
    assert_eq!(goal.position(), DVec2::new(2.5, 0.0));
    let ahead = mmae_sim::laser::cast_ray(g, goal.position(), DVec2::from_angle(goal.theta), 10.0);
    assert!(ahead > 2.0, "the goal looks {ahead} m ahead at {} deg", goal.theta.to_degrees());

    // A poses file beside the map wins.
    std::fs::write(dir.path().join("room.poses"), "0.5,0.5,45\n").unwrap();
    let world = World::load(&path).unwrap();
    assert_eq!(world.start_poses, [Pose::from_degrees(0.5, 0.5, 45.0)]);
}

#[test]
fn rotated_boxes_and_reflector_lines() {
    let text = "2D-Map\n\
                Resolution: 50\n\
                Cairn: Sim.BoxObstacle 0 0 90 \"\" ICON \"b\" 1000 0 2000 500\n\
                Cairn: Reflector 0 0 0 \"\" ICON \"r\" -1000 -1000 -1000 1000\n\
                MapInfo: BoundaryType Name=Glass IsData=1\n\
                Cairn: Glass 0 0 0 \"\" ICON \"g\" 500 -1000 900 -1000\n\
                DATA\n";
    let map = ariamap::parse(text, Path::new("t.map")).unwrap();
    let grid = map.rasterise(&RasterOptions::default(), Path::new("t.map")).unwrap();
    // The box (1..2, 0..0.5) turned a quarter about the origin lies at x -0.5..0, y 1..2.
    assert!(grid.is_occupied_at(DVec2::new(-0.25, 1.5)));
    assert!(!grid.is_occupied_at(DVec2::new(1.5, 0.25)));
    assert!(grid.is_occupied_at(DVec2::new(-1.0, 0.3)));
    assert!(grid.is_occupied_at(DVec2::new(0.7, -1.0)));
}

#[test]
fn resolution_is_configurable_and_points_fill_their_scan_cell() {
    let text = "2D-Map\nResolution: 100\nDATA\n0 0\n100 0\n200 0\n";
    let map = ariamap::parse(text, Path::new("t.map")).unwrap();
    for res in [0.02, 0.05, 0.1, 0.25] {
        let grid = map.rasterise(&RasterOptions { resolution_m: res, margin_m: 0.5 }, Path::new("t.map")).unwrap();
        assert_eq!(grid.resolution(), res);
        // A row of points 0.1 m apart is a wall 0.1 m thick from x = -0.05 to 0.25, gap-free.
        for x in [-0.04, 0.0, 0.05, 0.1, 0.149, 0.24] {
            assert!(grid.is_occupied_at(DVec2::new(x, 0.0)), "{res}: x = {x}");
        }
        if res < 0.1 {
            assert!(!grid.is_occupied_at(DVec2::new(0.1, 0.08)), "{res}");
        }
        assert!(!grid.is_occupied_at(DVec2::new(0.1, 0.3)), "{res}");
    }
    let err = map.rasterise(&RasterOptions { resolution_m: 0.0, margin_m: 1.0 }, Path::new("t.map")).unwrap_err();
    assert!(matches!(err, AriaMapError::BadResolution(_)), "{err}");
}

#[test]
fn damage_is_named_with_its_line() {
    let cases: [(&str, usize, &str); 10] = [
        ("", 0, "2D-Map"),
        ("\n\nLINES\n0 0 1 1\n", 3, "2D-Map"),
        ("2D-Map\nDATA\n0 0\n12 x\n", 4, "DATA point"),
        ("2D-Map\nDATA\n5\n", 3, "DATA point"),
        ("2D-Map\nLINES\n0 0 1\n", 3, "LINES line"),
        ("2D-Map\nLINES\n0 0 1 nan\n", 3, "LINES line"),
        ("2D-Map\nNumPoints: 3\nDATA\n0 0\n1 1\n", 2, "NumPoints says 3 but the DATA section has 2"),
        ("2D-Map\nNumLines: 0\nLINES\n0 0 1 1\n", 2, "NumLines says 0 but the LINES section has 1"),
        ("2D-Map\nResolution: fine\nDATA\n0 0\n", 2, "Resolution"),
        ("2D-Map\nCairn: RobotHome here 0 0 \"\" ICON \"h\"\nDATA\n0 0\n", 2, "Cairn RobotHome"),
    ];
    for (text, line, what) in cases {
        let err = ariamap::parse(text, Path::new("bad.map")).unwrap_err().to_string();
        assert!(err.contains(&format!("bad.map:{line}")), "{text:?}: {err}");
        assert!(err.contains(what), "{text:?}: {err}");
    }
    let err = ariamap::parse("2D-Map\nCairn: BoxObstacle 0 0 0 \"\" ICON \"b\"\n", Path::new("b.map")).unwrap_err();
    assert!(err.to_string().contains("b.map:2") && err.to_string().contains("corners"), "{err}");
    // A map with nothing in it makes no world; a file that is absent is named.
    let map = ariamap::parse("2D-Map\nCairn: Goal 0 0 0 \"\" ICON \"g\"\nDATA\n", Path::new("e.map")).unwrap();
    let err = map.rasterise(&RasterOptions::default(), Path::new("e.map")).unwrap_err();
    assert!(matches!(err, AriaMapError::Empty { .. }) && err.to_string().contains("e.map"), "{err}");
    let err = World::load(Path::new("/nonexistent/dir/x.map")).unwrap_err();
    assert!(matches!(err, WorldError::AriaMap(AriaMapError::Read { .. })) && err.to_string().contains("x.map"));
    // A map 2 km long at 5 cm is too large, and says how to make it fit.
    let map = ariamap::parse("2D-Map\nLINES\n0 0 2000000 0\n", Path::new("l.map")).unwrap();
    let err = map.rasterise(&RasterOptions::default(), Path::new("l.map")).unwrap_err().to_string();
    assert!(err.contains("--resolution"), "{err}");
}

#[test]
fn other_keywords_sensors_and_cairns_are_kept_or_skipped_never_refused() {
    let text = "2D-Map-Ex2\n\
                Sources: laser sonar\n\
                sonarMinPos: 0 0\n\
                sonarNumPoints: 7\n\
                Some line without a colon\n\
                Cairn: Weird\n\
                Cairn: GoalType 1 2\n\
                Cairn: Elevator x y z \"\" ICON \"\"\n\
                LINES\n\
                0 0 1000 0\n\
                sonar_DATA\n\
                5 5\n\
                sonar_LINES\n\
                1 2 3 4\n\
                DATA\n\
                0 500\n";
    let map = ariamap::parse(text, Path::new("x.map")).unwrap();
    assert_eq!(map.intro, "2D-Map-Ex2");
    assert_eq!((map.points.len(), map.lines.len(), map.other_sensor_data), (1, 1, 2));
    assert!(map.objects.is_empty());
    assert_eq!(map.skipped_lines, 7);
}

#[test]
fn any_world_written_as_a_map_reads_back_to_the_same_surface_and_scans() {
    let dir = tempfile::tempdir().unwrap();
    let config = GeneratorConfig { width_m: 16.0, height_m: 16.0, features: 12, start_poses: 4, ..Default::default() };
    let generated = generate::generate(3, &config);
    let path = dir.path().join("gen.map");
    ariamap::save(&generated.grid, &generated.start_poses, &path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("Resolution: 50\n") && text.contains("Cairn: RobotHome"), "{}", &text[..300]);
    let lines = text.lines().skip_while(|l| *l != "LINES").skip(1).take_while(|l| *l != "DATA").count();
    let points = text.lines().skip_while(|l| *l != "DATA").skip(1).count();
    assert!(lines > 10 && points > 0, "{lines} lines, {points} points");

    let back = World::load_with(&path, &RasterOptions { resolution_m: 0.05, margin_m: 1.0 }).unwrap();
    let (a, b) = (&generated.grid, &back.grid);
    // Every free cell is free again and every occupied cell beside free space is occupied again,
    // on the same cell lattice.
    let mut checked = 0;
    for j in 0..a.height() as i64 {
        for i in 0..a.width() as i64 {
            let p = a.cell_centre(i, j);
            let surface = a.is_occupied(i, j) && (-1..=1).any(|dj| (-1..=1).any(|di| !a.is_occupied(i + di, j + dj)));
            if !a.is_occupied(i, j) || surface {
                assert_eq!(b.is_occupied_at(p), a.is_occupied(i, j), "cell ({i}, {j}) at {p}");
                assert!((b.cell_centre(b.cell_of(p).0, b.cell_of(p).1) - p).length() < 1e-3);
                checked += 1;
            }
        }
    }
    assert!(checked > 10_000, "{checked}");
    // The poses come back (headings to 0.1 degree) and see the same scans.
    assert_eq!(back.start_poses.len(), generated.start_poses.len());
    for (p, q) in generated.start_poses.iter().zip(&back.start_poses) {
        assert!(p.distance_to(q) < 1e-3 && (p.theta - q.theta).abs() < 1e-3, "{p:?} {q:?}");
        let (sa, sb) = (scan(a, q), scan(b, q));
        for k in 0..BEAMS {
            assert!((sa[k] - sb[k]).abs() < 2e-3, "pose {q:?} beam {k}: {} vs {}", sa[k], sb[k]);
        }
    }
}

#[test]
fn a_built_in_corridor_written_as_a_map_keeps_its_walls_at_the_grid_edge() {
    // The built-in corridors have free cells reaching their walls only; a map_server map may have
    // free cells on its border, where the outside is the wall.
    let grid = Grid::new(40, 20, 0.05, DVec2::ZERO, vec![false; 800]).unwrap();
    let text = ariamap::format(&grid, &[Pose::new(1.0, 0.5, 0.0)]);
    let map = ariamap::parse(&text, Path::new("open.map")).unwrap();
    let back = map.rasterise(&RasterOptions::default(), Path::new("open.map")).unwrap();
    let ranges = scan(&back, &Pose::new(1.0, 0.5, 0.0));
    assert!((ranges[90] - 1.0).abs() < 1e-3, "{}", ranges[90]);
    assert!((ranges[180] - 0.5).abs() < 1e-3, "{}", ranges[180]);

    let short = World::builtin("short").unwrap();
    let text = ariamap::format(&short.grid, &short.start_poses);
    let back = ariamap::parse(&text, Path::new("short.map")).unwrap();
    let grid = back.rasterise(&RasterOptions { resolution_m: 0.02, margin_m: 1.0 }, Path::new("short.map")).unwrap();
    for p in &short.start_poses {
        let (sa, sb) = (scan(&short.grid, p), scan(&grid, p));
        assert!(sa.iter().zip(&sb).all(|(x, y)| (x - y).abs() < 2e-3), "{p:?}");
    }
}

#[test]
fn garbage_never_panics() {
    use proptest::prelude::*;
    let pieces = [
        "2D-Map\n",
        "DATA\n",
        "LINES\n",
        "1 2\n",
        "1 2 3 4\n",
        "Cairn: ",
        "Goal ",
        "BoxObstacle ",
        "\"",
        "x",
        " ",
        "\n",
        "-1e400 ",
        "NumPoints: 1\n",
        "MapInfo: SectorType Name=BoxObstacle Sim.Obstacle=yes\n",
        "5 ",
        "_DATA\n",
        ":",
    ];
    proptest!(ProptestConfig::with_cases(400), |(picks in proptest::collection::vec(0..pieces.len(), 0..40))| {
        let text: String = picks.iter().map(|&k| pieces[k]).collect();
        if let Ok(map) = ariamap::parse(&text, Path::new("p.map")) {
            let _ = map.rasterise(&RasterOptions { resolution_m: 0.1, margin_m: 0.2 }, Path::new("p.map"));
        }
    });
}
