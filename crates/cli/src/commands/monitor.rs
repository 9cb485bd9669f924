//! `garmentflow monitor`: a terminal view of a running cell through its control plane — the
//! tree with its running leaves, the stages' rates and handling times, the arm and gripper, the
//! latest perception — with keys to pause, resume, retry and stop it.

use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Args;
use garmentflow_nodes::control::{
    CellStatus, ControlClient, Request, StageWatch, StatusWatch, TreeLine, DEFAULT_CELL, STATUS_HEARTBEAT,
};
use garmentflow_nodes::runtime::{StageReport, REPORT_PERIOD};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind};
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph, Row, Table};
use ratatui::Frame;

/// Arguments of `garmentflow monitor`.
#[derive(Args)]
pub struct MonitorArgs {
    /// The cell's name: its executive's `GARMENTFLOW_CELL`.
    #[arg(long, env = "GARMENTFLOW_CELL", default_value = DEFAULT_CELL)]
    cell: String,
}

/// How often the view is drawn again when nothing happens.
const REDRAW: Duration = Duration::from_millis(100);

/// How long a command key waits for the cell's answer.
const ANSWER: Duration = Duration::from_secs(3);

/// How long the second `s` of a stop may follow the first.
const STOP_CONFIRM: Duration = Duration::from_secs(3);

/// What the monitor knows of the cell.
#[derive(Default)]
pub struct View {
    /// The cell's name.
    pub cell: String,
    /// The latest status, and when it came.
    pub status: Option<(CellStatus, Instant)>,
    /// The tree's outline (asked for once).
    pub tree: Vec<TreeLine>,
    /// Each node's latest report, and when it came.
    pub stages: BTreeMap<String, (StageReport, Instant)>,
    /// The answer to the last key, or what went wrong.
    pub message: String,
}

/// Runs `garmentflow monitor` until `q`; exit 1 when no such cell runs or there is no terminal.
pub fn run(args: &MonitorArgs) -> ExitCode {
    let opened = ControlClient::connect(&args.cell).and_then(|client| Ok((client, StatusWatch::open(&args.cell)?)));
    let (client, status) = match opened {
        Ok(ports) => ports,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let mut terminal = match ratatui::try_init() {
        Ok(t) => t,
        Err(e) => {
            ratatui::restore();
            eprintln!("error: the monitor needs a terminal: {e}");
            return ExitCode::from(1);
        }
    };
    let mut view = View { cell: args.cell.clone(), ..View::default() };
    let mut asked_tree: Option<Instant> = None;
    // The stages report where the cell's nodes meet its executive, which its status names.
    let mut stages: Option<(String, StageWatch)> = None;
    // A stop ends the task and the dataflow: the key is asked for twice.
    let mut stop_armed: Option<Instant> = None;
    let result = loop {
        if view.tree.is_empty() && asked_tree.is_none_or(|t| t.elapsed() > Duration::from_secs(2)) {
            asked_tree = Some(Instant::now());
            if let Ok(reply) = client.request(Request::Tree, ANSWER) {
                view.tree = reply.tree.unwrap_or_default();
            }
        }
        match status.latest() {
            Ok(Some(s)) => view.status = Some((s, Instant::now())),
            Ok(None) => {}
            Err(e) => view.message = e.to_string(),
        }
        let plane = view.status.as_ref().map(|(s, _)| s.plane.clone()).unwrap_or_default();
        if !plane.is_empty() && stages.as_ref().is_none_or(|(p, _)| *p != plane) {
            match StageWatch::open(&plane) {
                Ok(w) => stages = Some((plane, w)),
                Err(e) => view.message = e.to_string(),
            }
        }
        if let Some((_, watch)) = &stages {
            match watch.drain() {
                Ok(reports) => {
                    for r in reports {
                        view.stages.insert(r.node.clone(), (r, Instant::now()));
                    }
                }
                Err(e) => view.message = e.to_string(),
            }
        }
        if let Err(e) = terminal.draw(|f| draw(f, &view)) {
            break Err(e);
        }
        let key = match event::poll(REDRAW) {
            Ok(true) => match event::read() {
                Ok(Event::Key(k)) if k.kind == KeyEventKind::Press => k.code,
                Ok(_) => continue,
                Err(e) => break Err(e),
            },
            Ok(false) => continue,
            Err(e) => break Err(e),
        };
        let request = match key {
            KeyCode::Char('q') | KeyCode::Esc => break Ok(()),
            KeyCode::Char('p') => Request::Pause,
            KeyCode::Char('r') => Request::Resume,
            KeyCode::Char('t') => Request::Retry,
            KeyCode::Char('s') if stop_armed.is_some_and(|t| t.elapsed() < STOP_CONFIRM) => Request::Stop,
            KeyCode::Char('s') => {
                stop_armed = Some(Instant::now());
                view.message = "stop ends the task and the dataflow: press s again to stop".into();
                continue;
            }
            _ => continue,
        };
        stop_armed = None;
        view.message = match client.request(request.clone(), ANSWER) {
            Ok(reply) => {
                let verdict = if reply.ok { "done" } else { "refused" };
                view.status = Some((reply.status, Instant::now()));
                format!("{}: {verdict}: {}", request.as_str(), reply.message)
            }
            Err(e) => format!("{}: {e}", request.as_str()),
        };
    };
    ratatui::restore();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: the terminal: {e}");
            ExitCode::from(1)
        }
    }
}

/// Draws the view: the status on top, the tree on the left, the stages and the arm on the
/// right, the keys at the bottom.
pub fn draw(frame: &mut Frame<'_>, view: &View) {
    let [top, middle, bottom] =
        Layout::vertical([Constraint::Length(4), Constraint::Min(6), Constraint::Length(3)]).areas(frame.area());
    let [left, right] = Layout::horizontal([Constraint::Percentage(40), Constraint::Percentage(60)]).areas(middle);
    let [stages_area, arm_area] = Layout::vertical([Constraint::Min(4), Constraint::Length(8)]).areas(right);

    let status = view.status.as_ref().map(|(s, _)| s);
    frame.render_widget(
        Paragraph::new(status_lines(view)).block(Block::bordered().title(format!(" cell `{}` ", view.cell))),
        top,
    );

    let running = |n: &TreeLine| status.is_some_and(|s| n.is_running(s));
    let tree: Vec<Line> = view
        .tree
        .iter()
        .map(|n| {
            let text = format!("{}{}", "  ".repeat(n.depth), n.name);
            if running(n) {
                Line::from(Span::styled(
                    format!("> {text}"),
                    Style::default().fg(Color::Black).bg(Color::Yellow).add_modifier(Modifier::BOLD),
                ))
            } else {
                Line::from(format!("  {text}"))
            }
        })
        .collect();
    // Keep the running leaf in sight in a tree taller than the pane.
    let first_active = view.tree.iter().position(running).unwrap_or(0);
    let rows = left.height.saturating_sub(2) as usize;
    let scroll = first_active.saturating_sub(rows / 2) as u16;
    frame.render_widget(Paragraph::new(tree).scroll((scroll, 0)).block(Block::bordered().title(" tree ")), left);

    let stale = REPORT_PERIOD * 3;
    let rows: Vec<Row> = view
        .stages
        .values()
        .map(|(r, at)| {
            let hz = if r.period_s > 0.0 { r.inputs as f64 / r.period_s } else { 0.0 };
            let row = Row::new(vec![
                r.node.clone(),
                format!("{hz:.1}"),
                format!("{:.2}", r.mean_ms),
                format!("{:.2}", r.max_ms),
                r.errors.to_string(),
            ]);
            if at.elapsed() > stale {
                row.style(Style::default().fg(Color::DarkGray))
            } else {
                row
            }
        })
        .collect();
    let widths = [
        Constraint::Percentage(36),
        Constraint::Percentage(16),
        Constraint::Percentage(16),
        Constraint::Percentage(16),
        Constraint::Percentage(16),
    ];
    let title =
        if view.stages.is_empty() { " stages: no reports (they come from nodes under dora) " } else { " stages " };
    frame.render_widget(
        Table::new(rows, widths)
            .header(Row::new(["node", "inputs/s", "mean ms", "max ms", "errors"]).style(Style::default().bold()))
            .block(Block::bordered().title(title)),
        stages_area,
    );

    let mut arm = arm_lines(status);
    // A profile a node refused: it runs on its old one.
    for (r, _) in view.stages.values() {
        if let Some(e) = &r.profile_error {
            arm.push(Line::from(Span::styled(
                format!("{} kept its profile: {e}", r.node),
                Style::default().fg(Color::Red),
            )));
        }
    }
    frame.render_widget(
        Paragraph::new(arm).wrap(ratatui::widgets::Wrap { trim: true }).block(Block::bordered().title(" arm ")),
        arm_area,
    );

    let keys = Line::from(vec![
        Span::styled("p", Style::default().bold()),
        Span::raw(" pause  "),
        Span::styled("r", Style::default().bold()),
        Span::raw(" resume  "),
        Span::styled("t", Style::default().bold()),
        Span::raw(" retry  "),
        Span::styled("s s", Style::default().bold()),
        Span::raw(" stop  "),
        Span::styled("q", Style::default().bold()),
        Span::raw(" quit   "),
        Span::raw(view.message.clone()),
    ]);
    frame.render_widget(Paragraph::new(keys).block(Block::bordered()), bottom);
}

fn status_lines(view: &View) -> Vec<Line<'static>> {
    let Some((s, at)) = &view.status else {
        return vec![Line::from("waiting for the cell's status…")];
    };
    let colour = match s.phase.as_str() {
        "succeeded" => Color::Green,
        "failed" | "halted" => Color::Red,
        "paused" => Color::Yellow,
        _ => Color::Cyan,
    };
    let mut first = vec![
        Span::styled(s.phase.clone(), Style::default().fg(colour).add_modifier(Modifier::BOLD)),
        Span::raw(format!("   attempt {}", s.attempt)),
    ];
    if let Some(p) = &s.profile {
        first.push(Span::raw(format!("   profile {p}")));
    }
    if at.elapsed() > STATUS_HEARTBEAT * 3 {
        first.push(Span::styled(
            format!("   silent for {:.0} s", at.elapsed().as_secs_f64()),
            Style::default().fg(Color::Red),
        ));
    }
    let failure = format!("last failure: {}", s.last_failure.as_deref().unwrap_or("none"));
    vec![Line::from(first), Line::from(failure)]
}

fn arm_lines(status: Option<&CellStatus>) -> Vec<Line<'static>> {
    let Some(s) = status else { return Vec::new() };
    let joints = match s.joints {
        Some(q) => q.iter().map(|j| format!("{:7.1}", j.to_degrees())).collect::<Vec<_>>().join(" "),
        None => "no robot state yet".into(),
    };
    let gripper = match s.gripper_width {
        Some(w) => format!("{:.1} mm", w * 1e3),
        None => "no gripper state yet".into(),
    };
    let perception = match &s.perception {
        Some(p) => match (&p.grasp, &p.no_grasp) {
            (Some(g), _) => format!("grasp at [{:.3}, {:.3}, {:.3}] m (frame {})", g[0], g[1], g[2], p.frame_id),
            (None, reason) => format!("no grasp: {} (frame {})", reason.as_deref().unwrap_or("?"), p.frame_id),
        },
        None => "nothing perceived yet".into(),
    };
    vec![
        Line::from(format!("joints (deg) {joints}")),
        Line::from(format!("gripper      {gripper}")),
        Line::from(format!("perception   {perception}")),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use garmentflow_nodes::control::PerceptionSeen;
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;

    fn screen(view: &View) -> String {
        let mut terminal = Terminal::new(TestBackend::new(100, 24)).unwrap();
        terminal.draw(|f| draw(f, view)).unwrap();
        let buffer = terminal.backend().buffer().clone();
        let mut text = String::new();
        for y in 0..buffer.area.height {
            for x in 0..buffer.area.width {
                text.push_str(buffer[(x, y)].symbol());
            }
            text.push('\n');
        }
        text
    }

    #[test]
    fn the_view_shows_the_running_leaf_the_stages_and_the_arm() {
        let line = |uid: u16, depth: usize, name: &str| TreeLine { uid, depth, id: name.into(), name: name.into() };
        let status = CellStatus {
            cell: "left".into(),
            phase: "running".into(),
            active: vec!["Lift".into()],
            active_uids: vec![3],
            attempt: 2,
            last_failure: Some("Grasp: nothing between the fingers".into()),
            joints: Some([0.0, -1.5708, 1.5708, 0.0, 0.0, 0.0]),
            gripper_width: Some(0.012),
            perception: Some(PerceptionSeen {
                frame_id: "f42".into(),
                grasp: Some([0.45, -0.1, 0.02, 0.0, 0.0, 0.0, 1.0]),
                no_grasp: None,
            }),
            ..CellStatus::default()
        };
        let report = StageReport {
            node: "segmenter".into(),
            period_s: 1.0,
            inputs: 30,
            outputs: 15,
            errors: 0,
            mean_ms: 4.25,
            max_ms: 9.5,
            profile_error: None,
        };
        let refused =
            StageReport { node: "pose".into(), profile_error: Some("missing field `grasp`".into()), ..report.clone() };
        let view = View {
            cell: "left".into(),
            status: Some((status, Instant::now())),
            tree: vec![line(1, 0, "Task"), line(2, 1, "Grasp"), line(3, 1, "Lift"), line(4, 1, "Lift")],
            stages: [
                ("segmenter".to_string(), (report, Instant::now())),
                ("pose".to_string(), (refused, Instant::now())),
            ]
            .into(),
            message: String::new(),
        };
        let text = screen(&view);
        for shown in [
            "cell `left`",
            "running",
            "attempt 2",
            "Grasp: nothing between the fingers",
            ">   Lift",
            "segmenter",
            "30.0",
            "4.25",
            "-90.0",
            "12.0 mm",
            "grasp at [0.450, -0.100, 0.020] m (frame f42)",
            "p pause",
            "pose kept its profile",
        ] {
            assert!(text.contains(shown), "`{shown}` not on the screen:\n{text}");
        }
        assert!(!text.contains(">   Grasp"), "only the running leaf is marked:\n{text}");
        assert_eq!(text.matches(">   Lift").count(), 1, "of two nodes named Lift, the one running:\n{text}");

        let empty = screen(&View { cell: "left".into(), ..View::default() });
        assert!(empty.contains("waiting for the cell's status"), "{empty}");
        assert!(empty.contains("no reports"), "{empty}");
    }
}
