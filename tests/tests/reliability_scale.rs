//! Large trees. In the suite: a URDF of 1000 links (990 fixed: sensor and
//! tool frames, massless frames, small masses) with 10 actuated joints
//! loads and reduces to 10 bodies, and its workspace facts are computed
//! (the 117-link, 9-joint tree of tests/data/unusual goes through `check`
//! and `generate` in reliability_corpus.rs).
//!
//! On demand (ignored: a measurement of minutes, not a test of behaviour):
//! `measure_generation_time_against_actuated_joints` times each stage for
//! 120-link trees with 4..32 actuated joints; the figures are in
//! docs/reliability.md. Run it with
//! `cargo test -p jointgen-tests --test reliability_scale -- --ignored --nocapture`.

use std::path::Path;
use std::time::Instant;

use jointgen::pipeline::{self, GenerateOptions};
use jointgen::robot::{self, MemFiles};

/// A chain-shaped tree of `links` links: a trunk of links carrying two
/// side frames each (one massless, one with a small mass), `actuated`
/// revolute joints spread along the trunk (axes z, y, x in turn, rpy on
/// every origin), every other joint fixed. Returns (TOML, URDF).
fn tree(name: &str, actuated: usize, links: usize, warn: bool) -> (String, String) {
    let trunk = actuated.max((links - 1) / 3);
    let step = trunk as f64 / actuated as f64;
    let act_at: Vec<usize> = (0..actuated).map(|i| (i as f64 * step) as usize).collect();
    let mut l = vec!["<link name=\"base_link\"/>".to_owned()];
    let mut j = Vec::new();
    let mut names = Vec::new();
    let mut parent = "base_link".to_owned();
    let mut count = 1;
    for i in 0..trunk {
        let link = format!("t{i}");
        l.push(format!(
            "<link name=\"{link}\"><inertial><origin xyz=\"0.01 0 0\" rpy=\"0.1 0.2 0.3\"/><mass value=\"0.05\"/>\
             <inertia ixx=\"2e-5\" ixy=\"0\" ixz=\"0\" iyy=\"2e-5\" iyz=\"0\" izz=\"2e-5\"/></inertial></link>"
        ));
        count += 1;
        if act_at.contains(&i) {
            let jn = format!("a{}", names.len());
            let axis = ["0 0 1", "0 1 0", "1 0 0"][(names.len() + 1) % 3];
            j.push(format!(
                "<joint name=\"{jn}\" type=\"revolute\"><origin xyz=\"0.02 0 0\" rpy=\"0.3 -0.2 0.1\"/>\
                 <parent link=\"{parent}\"/><child link=\"{link}\"/><axis xyz=\"{axis}\"/>\
                 <limit lower=\"-1.5\" upper=\"1.5\"/></joint>"
            ));
            names.push(jn);
        } else {
            j.push(format!(
                "<joint name=\"f{i}\" type=\"fixed\"><origin xyz=\"0.02 0 0\" rpy=\"0 0 0.05\"/>\
                 <parent link=\"{parent}\"/><child link=\"{link}\"/></joint>"
            ));
        }
        for b in 0..2 {
            if count >= links {
                break;
            }
            let side = format!("s{i}_{b}");
            l.push(if b == 0 {
                format!("<link name=\"{side}\"/>")
            } else {
                format!(
                    "<link name=\"{side}\"><inertial><mass value=\"0.01\"/><inertia ixx=\"1e-5\" ixy=\"0\" ixz=\"0\" \
                     iyy=\"1e-5\" iyz=\"0\" izz=\"1e-5\"/></inertial></link>"
                )
            });
            count += 1;
            j.push(format!(
                "<joint name=\"fs{i}_{b}\" type=\"fixed\"><origin xyz=\"0 0.02 0\" rpy=\"1.57 0 0\"/>\
                 <parent link=\"{link}\"/><child link=\"{side}\"/></joint>"
            ));
        }
        parent = link;
    }
    let urdf = format!(
        "<robot name=\"{name}\">\n{}\n{}\n</robot>\n",
        l.join("\n"),
        j.join("\n")
    );
    let mut toml =
        format!("name = \"{name}\"\nurdf = \"{name}.urdf\"\ngravity = [0.0, 0.0, -9.81]\n");
    if warn {
        toml.push_str("[design.independent]\ncoupled_check = \"warn\"\n");
    }
    for jn in &names {
        toml.push_str(&format!(
            "[drive.{jn}]\nstiffness = 2000.0\nmotor_inertia = 0.5\nmotor_damping = 0.5\ntime_constant = 0.005\ngain = 2.0\n"
        ));
    }
    (toml, urdf)
}

fn load(name: &str, actuated: usize, links: usize, warn: bool) -> (robot::Robot, usize) {
    let (toml, urdf) = tree(name, actuated, links, warn);
    let count = urdf.matches("<link ").count();
    let files = MemFiles::new().with(format!("{name}.urdf"), urdf);
    let r = robot::parse(Path::new(&format!("{name}.toml")), toml.as_bytes(), &files)
        .unwrap_or_else(|e| panic!("{e}"));
    (r, count)
}

#[test]
fn a_thousand_links_reduce_to_the_actuated_bodies() {
    let (r, links) = load("wide", 10, 1000, true);
    assert_eq!(links, 1000);
    assert_eq!(r.dof(), 10);
    let merged: usize = r.joints.iter().map(|j| j.merged_links.len() + 1).sum();
    assert!(merged > 900, "{merged} links in the bodies");
    let facts = jointgen::dynamics::workspace::facts(&r).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        facts.samples.len(),
        jointgen::dynamics::workspace::SAMPLE_COUNT
    );
    assert!(facts.m0_workspace.iter().all(|m| m.is_finite() && *m > 0.0));
}

#[test]
#[ignore = "a measurement (minutes): run on demand, figures in docs/reliability.md"]
fn measure_generation_time_against_actuated_joints() {
    println!("links  n  parse(s)  facts(s)  design(s)  generate(s)  module(MB)");
    for n in [4, 8, 12, 16, 24, 32] {
        let t0 = Instant::now();
        let (r, links) = load("scale", n, 120, true);
        let t_parse = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let facts = jointgen::dynamics::workspace::facts(&r).unwrap_or_else(|e| panic!("{e}"));
        let t_facts = t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let _ = jointgen::design::design(&r, &facts).unwrap_or_else(|e| panic!("{e}"));
        let t_design = t2.elapsed().as_secs_f64();
        let t3 = Instant::now();
        let g = pipeline::generate(&r, &GenerateOptions::new()).unwrap_or_else(|e| panic!("{e}"));
        let t_gen = t3.elapsed().as_secs_f64();
        println!(
            "{links:5} {n:2} {t_parse:9.3} {t_facts:9.3} {t_design:10.3} {t_gen:12.3} {:11.1}",
            g.module.source.len() as f64 / 1e6
        );
    }
}
