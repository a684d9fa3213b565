//! Missions: tasks in language revealed one at a time, and when a task counts as done.

mod core;
mod cost;
mod termination;

pub use core::{MapCore, VehicleView};
pub use cost::{CostModel, CostProfile, CostedTask, TaskCost, Work};

pub use termination::{
    OracleTermination, RelevancyTermination, Termination, TerminationInput, termination_for,
};

use crate::config::{MissionConfig, TaskConfig};

/// The ordered tasks of a mission and which one is current.
#[derive(Debug, Clone)]
pub struct TaskQueue {
    tasks: Vec<TaskConfig>,
    current: usize,
}

impl TaskQueue {
    pub fn new(config: &MissionConfig) -> Self {
        Self {
            tasks: config.tasks.clone(),
            current: 0,
        }
    }

    pub fn current(&self) -> Option<&TaskConfig> {
        self.tasks.get(self.current)
    }

    pub fn index(&self) -> usize {
        self.current
    }

    pub fn len(&self) -> usize {
        self.tasks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tasks.is_empty()
    }

    /// Moves to the next task; `None` when the mission is over.
    pub fn advance(&mut self) -> Option<&TaskConfig> {
        self.current = (self.current + 1).min(self.tasks.len());
        self.current()
    }
}
