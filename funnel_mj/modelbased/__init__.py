"""What uses the plant model, labelled so in every output: computed torque, feasibility, designs."""
