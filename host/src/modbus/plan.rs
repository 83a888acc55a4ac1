//! Which requests one cycle makes: registers next to each other in one table are read (or
//! written) by one request, so a cycle costs as few round trips as the register map allows.

use super::protocol::Table;

/// Most registers one read may ask for (Modbus: 125), and one write may carry (123).
const MAX_READ: usize = 125;
const MAX_WRITE: usize = 123;

/// One read request and where its registers go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadSpan {
    pub table: Table,
    pub start: u16,
    pub count: u16,
    /// (point index, offset of its register in the reply).
    pub points: Vec<(usize, usize)>,
}

/// One write request: the points whose values fill registers `start`, `start + 1`, ...
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriteSpan {
    pub start: u16,
    pub points: Vec<usize>,
}

/// Read spans for points at `(table, register)`; points may share a register.
pub fn reads(points: &[(Table, u16)]) -> Vec<ReadSpan> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by_key(|&i| points[i]);
    let mut spans: Vec<ReadSpan> = Vec::new();
    for i in order {
        let (table, register) = points[i];
        let extends = spans.last().is_some_and(|s| {
            let end = usize::from(s.start) + usize::from(s.count);
            s.table == table && usize::from(register) <= end && usize::from(register) < usize::from(s.start) + MAX_READ
        });
        if !extends {
            spans.push(ReadSpan { table, start: register, count: 0, points: Vec::new() });
        }
        let span = spans.last_mut().expect("pushed above");
        let offset = usize::from(register - span.start);
        span.count = span.count.max(offset as u16 + 1);
        span.points.push((i, offset));
    }
    spans
}

/// Write spans for points at distinct holding `registers`.
pub fn writes(registers: &[u16]) -> Vec<WriteSpan> {
    let mut order: Vec<usize> = (0..registers.len()).collect();
    order.sort_by_key(|&i| registers[i]);
    let mut spans: Vec<WriteSpan> = Vec::new();
    for i in order {
        let extends = spans.last().is_some_and(|s| {
            usize::from(registers[i]) == usize::from(s.start) + s.points.len() && s.points.len() < MAX_WRITE
        });
        if extends {
            spans.last_mut().expect("checked").points.push(i);
        } else {
            spans.push(WriteSpan { start: registers[i], points: vec![i] });
        }
    }
    spans
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbouring_registers_share_a_request_and_tables_and_gaps_split_them() {
        let points = [(Table::Input, 2), (Table::Input, 0), (Table::Holding, 1), (Table::Input, 1), (Table::Input, 9)];
        let spans = reads(&points);
        assert_eq!(spans.len(), 3, "{spans:?}");
        assert_eq!((spans[0].table, spans[0].start, spans[0].count), (Table::Input, 0, 3));
        assert_eq!(spans[0].points, [(1, 0), (3, 1), (0, 2)]);
        assert_eq!((spans[1].start, spans[1].count, &spans[1].points), (9, 1, &vec![(4, 0)]));
        assert_eq!((spans[2].table, spans[2].start), (Table::Holding, 1));
        // Two points on one register read it once.
        let shared = reads(&[(Table::Input, 5), (Table::Input, 5)]);
        assert_eq!((shared.len(), shared[0].count), (1, 1));
    }

    #[test]
    fn long_runs_are_cut_at_the_protocol_limits() {
        let many: Vec<(Table, u16)> = (0..300).map(|r| (Table::Input, r)).collect();
        let counts: Vec<u16> = reads(&many).iter().map(|s| s.count).collect();
        assert_eq!(counts, [125, 125, 50]);
        let registers: Vec<u16> = (0..130).chain([200]).collect();
        let spans = writes(&registers);
        let sizes: Vec<(u16, usize)> = spans.iter().map(|s| (s.start, s.points.len())).collect();
        assert_eq!(sizes, [(0, 123), (123, 7), (200, 1)]);
    }
}
