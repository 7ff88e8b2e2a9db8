//! Travel times: path length between subtask locations (and from each
//! robot's start) divided by the robot's speed. Straight-line distances,
//! precomputed once per problem.

use super::problem::{Robot, Subtask};

/// Distances between all subtask locations and from every robot start.
#[derive(Clone, Debug)]
pub struct Travel {
    n: usize,
    /// `between[i * n + j]`: distance from subtask i's location to subtask j's.
    between: Vec<f64>,
    /// `from_start[r * n + j]`: distance from robot r's start to subtask j.
    from_start: Vec<f64>,
    speed: Vec<f64>,
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

impl Travel {
    pub fn euclidean(robots: &[Robot], subtasks: &[Subtask]) -> Travel {
        let n = subtasks.len();
        let mut between = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                between[i * n + j] = distance(subtasks[i].location, subtasks[j].location);
            }
        }
        let mut from_start = vec![0.0; robots.len() * n];
        for (r, robot) in robots.iter().enumerate() {
            for j in 0..n {
                from_start[r * n + j] = distance(robot.start, subtasks[j].location);
            }
        }
        Travel { n, between, from_start, speed: robots.iter().map(|r| r.speed).collect() }
    }

    /// Time robot `r` needs from subtask `from` (its start when `None`) to `to`.
    pub fn time(&self, r: usize, from: Option<usize>, to: usize) -> f64 {
        let d = match from {
            Some(i) => self.between[i * self.n + to],
            None => self.from_start[r * self.n + to],
        };
        d / self.speed[r]
    }
}
