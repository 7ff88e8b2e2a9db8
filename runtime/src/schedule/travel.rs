//! Travel times: path length between subtask locations (and from each
//! robot's start) divided by the robot's speed, precomputed once per
//! problem. Straight-line distances by default; on an occupancy grid, the
//! shortest 8-connected path between the locations' cells (one Dijkstra
//! search from each location, which is A* with a zero heuristic run to every
//! target at once).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::problem::{Point, Robot, Subtask};

/// An occupancy grid: `blocked[row * width + column]`, cells `cell` metres
/// wide, cell (0, 0) with its lower corner at `origin`.
#[derive(Clone, Debug)]
pub struct Grid {
    pub origin: Point,
    pub cell: f64,
    pub width: usize,
    pub height: usize,
    pub blocked: Vec<bool>,
}

impl Grid {
    /// The cell holding a point, clamped to the grid.
    fn cell_of(&self, p: Point) -> usize {
        let clamp = |v: f64, n: usize| ((v / self.cell).floor().max(0.0) as usize).min(n - 1);
        let column = clamp(p[0] - self.origin[0], self.width);
        let row = clamp(p[1] - self.origin[1], self.height);
        row * self.width + column
    }

    /// Path lengths from cell `from` to every cell (infinite where unreachable).
    /// Diagonal steps may not cut the corner of a blocked cell.
    fn distances_from(&self, from: usize) -> Vec<f64> {
        let mut distance = vec![f64::INFINITY; self.width * self.height];
        let mut heap = BinaryHeap::new();
        distance[from] = 0.0;
        heap.push(Visit { distance: 0.0, cell: from });
        while let Some(Visit { distance: d, cell }) = heap.pop() {
            if d > distance[cell] {
                continue;
            }
            let (row, column) = ((cell / self.width) as isize, (cell % self.width) as isize);
            for (dr, dc) in [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)] {
                let (r, c) = (row + dr, column + dc);
                if r < 0 || c < 0 || r >= self.height as isize || c >= self.width as isize {
                    continue;
                }
                let free = |r: isize, c: isize| !self.blocked[r as usize * self.width + c as usize];
                if !free(r, c) || (dr != 0 && dc != 0 && (!free(row + dr, column) || !free(row, column + dc)))
                {
                    continue;
                }
                let step = if dr != 0 && dc != 0 { std::f64::consts::SQRT_2 } else { 1.0 } * self.cell;
                let next = r as usize * self.width + c as usize;
                if d + step < distance[next] {
                    distance[next] = d + step;
                    heap.push(Visit { distance: d + step, cell: next });
                }
            }
        }
        distance
    }
}

#[derive(PartialEq)]
struct Visit {
    distance: f64,
    cell: usize,
}
impl Eq for Visit {}
impl PartialOrd for Visit {
    fn partial_cmp(&self, other: &Visit) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Visit {
    fn cmp(&self, other: &Visit) -> Ordering {
        other.distance.total_cmp(&self.distance).then(other.cell.cmp(&self.cell))
    }
}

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

    /// Shortest paths on `grid` (at least the straight line); two points in
    /// one cell are a straight line apart. `Err(subtask)` when a subtask cannot be reached from some
    /// robot's start or another subtask.
    pub fn on_grid(robots: &[Robot], subtasks: &[Subtask], grid: &Grid) -> Result<Travel, usize> {
        let n = subtasks.len();
        let cells: Vec<usize> = subtasks.iter().map(|s| grid.cell_of(s.location)).collect();
        let path = |from: Point, from_cell: usize, to: usize, table: &[f64]| {
            // Never shorter than the straight line (cell centres can be closer than the points).
            let straight = distance(from, subtasks[to].location);
            if from_cell == cells[to] { straight } else { table[cells[to]].max(straight) }
        };
        let mut travel = Travel::euclidean(robots, subtasks);
        for i in 0..n {
            let table = grid.distances_from(cells[i]);
            for j in 0..n {
                travel.between[i * n + j] = path(subtasks[i].location, cells[i], j, &table);
            }
        }
        for (r, robot) in robots.iter().enumerate() {
            let cell = grid.cell_of(robot.start);
            let table = grid.distances_from(cell);
            for j in 0..n {
                travel.from_start[r * n + j] = path(robot.start, cell, j, &table);
            }
        }
        let unreachable = (0..n).find(|&j| {
            (0..n).any(|i| travel.between[i * n + j].is_infinite())
                || (0..robots.len()).any(|r| travel.from_start[r * n + j].is_infinite())
        });
        match unreachable {
            Some(j) => Err(j),
            None => Ok(travel),
        }
    }

    /// The same distances for a selection of subtasks, renumbered in the
    /// order given.
    pub fn restricted(&self, subtasks: &[usize]) -> Travel {
        let n = subtasks.len();
        let between = subtasks
            .iter()
            .flat_map(|&i| subtasks.iter().map(move |&j| self.between[i * self.n + j]))
            .collect();
        let from_start = (0..self.speed.len())
            .flat_map(|r| subtasks.iter().map(move |&j| self.from_start[r * self.n + j]))
            .collect();
        Travel { n, between, from_start, speed: self.speed.clone() }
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
